"""Camera keyframes in world metres and their interpolation.

Position: a C1 Catmull-Rom spline whose knots are the keyframes' frame
numbers (the non-uniform "finite-difference" Catmull-Rom: the tangent at key
i is (p[i+1] − p[i−1]) / (t[i+1] − t[i−1]), one-sided at the ends). Knots in
*time* rather than centripetal knots make velocity continuous in time, which
is what a flight needs; with evenly spaced keys it is the classic uniform
Catmull-Rom, and two keys give a straight flight at constant speed.

Angles: heading, bank, sun heading and cloud heading follow the shortest arc
between consecutive keys (350° → 10° passes 0°); pitch is interpolated as is
and clipped to ±90°. Field of view: ``log(tan(fov/2))`` (= −log zoom) is
interpolated, so the image scale changes by a constant factor per frame
(zoom 1 → 4 is 2 halfway) and every value is a valid fov in (0°, 180°).
Exposure, sun and clouds use the same spline (or linear) as the position;
an optional value is ``None`` before the first key that sets it.

Example
-------
>>> a = CameraKey(frame=1, position=(0.0, 0.0, 100.0), heading=350.0)
>>> b = CameraKey(frame=3, position=(20.0, 0.0, 100.0), heading=10.0)
>>> mid = interpolate_path([a, b], [2])[0]
>>> mid.position, round(mid.heading, 9) % 360
((10.0, 0.0, 100.0), 0.0)
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from projections.camera import Camera, fov_to_zoom, zoom_to_fov

from .errors import TgsError, TgsWarning
from .limits import MAX_FRAME_NUMBER, MAX_FRAMES, MAX_ZOOM, MIN_ZOOM
from .script import read_script
from .state import FrameState, state_warnings
from .views import is_cube_view_script

__all__ = ["CameraKey", "interpolate_path", "interpolate_subframes", "shutter_poses", "load_camera_path", "keys_from_states", "key_to_state",
           "tween_frames"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class CameraKey:
    """The camera (and sky) at one frame, positions in world metres (docs/conventions.md).

    ``fov`` is the horizontal field of view in degrees (Terragen zoom z gives
    fov = 2·atan(1/z)); ``sun`` is (heading, altitude) in degrees,
    ``cloud_pos`` and ``cloud_vel`` (speed, heading) are the script's values.

    Examples
    --------
    >>> CameraKey(frame=1, position=(0.0, 0.0, 50.0), heading=90.0).camera(8, 4).basis()[2].round(6)
    array([1., 0., 0.])
    """

    frame: int
    position: Vec3
    heading: float = 0.0
    pitch: float = 0.0
    bank: float = 0.0
    fov: float = 60.0
    exposure: float | None = None
    sun: tuple[float, float] | None = None
    cloud_pos: tuple[float, float] | None = None
    cloud_vel: tuple[float, float] | None = None

    def camera(self, width: int, height: int) -> Camera:
        """This key as a :class:`projections.Camera` of the given image size."""
        return Camera(position=tuple(float(v) for v in self.position), heading=self.heading,
                      pitch=self.pitch, bank=self.bank, fov=self.fov, width=width, height=height)


def _unwrap(deg: np.ndarray) -> np.ndarray:
    """Angles made continuous along the shortest arc between neighbours."""
    d = np.diff(deg)
    d = (d + 180.0) % 360.0 - 180.0
    return np.concatenate([deg[:1], deg[:1] + np.cumsum(d)])


def _interpolator(t: np.ndarray, v: np.ndarray, method: str) -> Callable[[np.ndarray], np.ndarray]:
    """Curve through (t[i], v[i]) (v is (n, d)), evaluated at clamped times."""
    if len(t) == 1:
        return lambda x: np.repeat(v[:1], len(np.atleast_1d(x)), axis=0)
    if method == "linear":
        return lambda x: np.stack([np.interp(x, t, v[:, j]) for j in range(v.shape[1])], axis=-1)
    m = np.empty_like(v)
    m[1:-1] = (v[2:] - v[:-2]) / (t[2:] - t[:-2])[:, None]
    m[0] = (v[1] - v[0]) / (t[1] - t[0])
    m[-1] = (v[-1] - v[-2]) / (t[-1] - t[-2])
    spline = CubicHermiteSpline(t, v, m, axis=0)
    return lambda x: spline(np.clip(x, t[0], t[-1]))


# channel name → (CameraKey fields combined, which columns are wrapped angles)
_OPTIONAL = {"exposure": (False,), "sun": (True, False), "cloud_pos": (False, False), "cloud_vel": (False, True)}


def _channel(keys: Sequence[CameraKey], name: str, method: str):
    """(first defined time, interpolator, wrap mask) for an optional channel, or None."""
    wrap = _OPTIONAL[name]
    defined = [k for k in keys if getattr(k, name) is not None]
    if not defined:
        return None
    t = np.array([k.frame for k in defined], dtype=float)
    v = np.array([np.atleast_1d(getattr(k, name)) for k in defined], dtype=float)
    for j, w in enumerate(wrap):
        if w:
            v[:, j] = _unwrap(v[:, j])
    return t[0], _interpolator(t, v, method), wrap


def _arc_length_times(pos: Callable, t0: float, t1: float, n_keys: int, ft: np.ndarray) -> np.ndarray:
    """Times at which the path has covered the same fraction of its length as ``ft`` of its duration."""
    dense = np.linspace(t0, t1, 256 * max(n_keys - 1, 1) + 1)
    p = pos(dense)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if cum[-1] <= 1e-12:
        return ft
    s = cum[-1] * (ft - t0) / (t1 - t0)
    return np.interp(s, cum, dense)


def interpolate_path(keys: Sequence[CameraKey], frames: Sequence[int], method: str = "spline",
                     constant_speed: bool = False) -> list[CameraKey]:
    """One :class:`CameraKey` per requested frame, interpolated between keyframes.

    Parameters
    ----------
    keys : sequence of CameraKey
        Keyframes, any order; no two on the same frame.
    frames : sequence of int
        Frame numbers wanted, any order. Frames before the first key or after
        the last get the end key (with their own frame number).
    method : {"spline", "linear"}
        C1 Catmull-Rom (see the module notes) or piecewise linear.
    constant_speed : bool
        Reparameterise by arc length: the camera covers equal distances in
        equal frames between the first and last key. The path still passes
        through every keyframe, but only the end keys stay on their frames;
        the other channels follow the position along the path.

    Returns
    -------
    list of CameraKey
        A key equal to the keyframe is returned for a frame that is a
        keyframe's frame (with ``constant_speed``: the end keys only).

    Raises
    ------
    TgsError
        No keys, two keys on one frame, or an unknown method.

    Examples
    --------
    >>> a = CameraKey(frame=0, position=(0.0, 0.0, 0.0), fov=90.0)
    >>> b = CameraKey(frame=4, position=(40.0, 0.0, 0.0), fov=90.0)
    >>> [k.position[0] for k in interpolate_path([a, b], range(5))]
    [0.0, 10.0, 20.0, 30.0, 40.0]
    """
    frames = [int(f) for f in frames]
    return _evaluate(keys, frames, np.array(frames, dtype=float), method, constant_speed)


def interpolate_subframes(keys: Sequence[CameraKey], frame: int, offsets: Sequence[float], method: str = "spline",
                          constant_speed: bool = False) -> list[CameraKey]:
    """The camera at times ``frame + offset`` (fractions of a frame) on the path :func:`interpolate_path` draws.

    For motion blur: the samples of one frame spread over its shutter. Each returned key has
    ``frame = frame`` (the frame the times belong to); offset 0 gives exactly that frame's
    :func:`interpolate_path` key. Times beyond the first or last key get the end key, as frames do.

    Examples
    --------
    >>> a = CameraKey(frame=0, position=(0.0, 0.0, 0.0), heading=0.0)
    >>> b = CameraKey(frame=4, position=(40.0, 0.0, 0.0), heading=40.0)
    >>> [(k.position[0], k.heading) for k in interpolate_subframes([a, b], 2, [-0.25, 0.0, 0.5], "linear")]
    [(17.5, 17.5), (20.0, 20.0), (25.0, 25.0)]
    """
    frame = int(frame)
    times = np.array([frame + float(o) for o in offsets], dtype=float)
    if not np.all(np.isfinite(times)):
        raise TgsError(None, None, f"sub-frame offsets must be finite numbers, got {list(offsets)}")
    return _evaluate(keys, [frame] * len(times), times, method, constant_speed)


def shutter_poses(keys: Sequence[CameraKey], frame: int, shutter: float, samples: int, method: str = "spline",
                  constant_speed: bool = False) -> tuple:
    """The camera's poses (position, heading, pitch, bank) at the motion-blur samples' times around ``frame``
    (``projections.rays.shutter_times``), on the path :func:`interpolate_path` draws; for
    ``projections.rays.motion_camera``.

    Examples
    --------
    >>> a, b = CameraKey(0, (0.0, 0.0, 0.0)), CameraKey(10, (100.0, 0.0, 0.0))
    >>> [p[0][0] for p in shutter_poses([a, b], 5, 0.5, 3, "linear")]
    [50.0, 48.75, 51.25]
    """
    from projections.rays import shutter_times

    path = interpolate_subframes(keys, frame, shutter_times(samples, shutter), method=method,
                                 constant_speed=constant_speed)
    return tuple((tuple(float(v) for v in k.position), float(k.heading), float(k.pitch), float(k.bank)) for k in path)


def _evaluate(keys: Sequence[CameraKey], frames: list[int], times: np.ndarray, method: str,
              constant_speed: bool) -> list[CameraKey]:
    """One key per time (``frames`` the frame numbers the keys get), interpolated between keyframes."""
    if method not in ("spline", "linear"):
        raise TgsError(None, None, f"interpolation method must be 'spline' or 'linear', got {method!r}")
    if not keys:
        raise TgsError(None, None, "no keyframes to interpolate")
    keys = sorted(keys, key=lambda k: k.frame)
    by_frame: dict[int, CameraKey] = {}
    for k in keys:
        if k.frame in by_frame:
            raise TgsError(None, None, f"two keyframes share frame {k.frame}")
        by_frame[k.frame] = k
    if not frames:
        return []
    t = np.array([k.frame for k in keys], dtype=float)
    t0, t1 = t[0], t[-1]
    ft = np.clip(times, t0, t1)

    for k in keys:
        _check_key(k)
    pos = _interpolator(t, np.array([k.position for k in keys], dtype=float), method)
    angles = np.array([[k.heading, k.pitch, k.bank] for k in keys], dtype=float)
    angles[:, 0], angles[:, 2] = _unwrap(angles[:, 0]), _unwrap(angles[:, 2])
    ang = _interpolator(t, angles, method)
    lz = _interpolator(t, np.array([[math.log(math.tan(math.radians(k.fov) / 2.0))] for k in keys]), method)
    optional = {name: _channel(keys, name, method) for name in _OPTIONAL}

    tt = _arc_length_times(pos, t0, t1, len(keys), ft) if constant_speed and len(keys) > 1 else ft
    P, A, L = pos(tt), ang(tt), lz(tt)
    opt_vals = {name: (ch[1](tt) if ch is not None else None) for name, ch in optional.items()}

    out: list[CameraKey] = []
    for i, (f, ti) in enumerate(zip(frames, tt)):
        exact = int(ti) == ti and int(ti) in by_frame and (not constant_speed or ti in (t0, t1))
        if exact:
            out.append(replace(by_frame[int(ti)], frame=f))
            continue
        fields = {}
        for name, ch in optional.items():
            if ch is None or ti < ch[0]:
                fields[name] = None
                continue
            v = opt_vals[name][i]
            v = [float(x % 360.0) if w else float(x) for x, w in zip(v, ch[2])]
            fields[name] = v[0] if name == "exposure" else tuple(v)
        bank = float((A[i, 2] + 180.0) % 360.0 - 180.0)
        out.append(CameraKey(
            frame=f, position=tuple(float(x) for x in P[i]), heading=float(A[i, 0] % 360.0),
            pitch=float(np.clip(A[i, 1], -90.0, 90.0)), bank=bank,
            fov=math.degrees(2.0 * math.atan(math.exp(float(L[i, 0])))), **fields))
    return out


def _check_key(k: CameraKey) -> None:
    """A key the splines can use: finite numbers, a field of view strictly between 0° and 180°."""
    values = [*k.position, k.heading, k.pitch, k.bank, k.fov]
    for name in ("exposure", "sun", "cloud_pos", "cloud_vel"):
        v = getattr(k, name)
        if v is not None:
            values += list(np.atleast_1d(v))
    try:
        ok = all(math.isfinite(float(v)) for v in values) and len(k.position) == 3
    except (TypeError, ValueError):
        ok = False
    if not ok or not 0.0 < k.fov < 180.0:
        raise TgsError(None, None, f"keyframe at frame {k.frame}: expected finite numbers and a field of view "
                                   f"between 0 and 180 degrees, got {k}")


def tween_frames(keys: Sequence[CameraKey]) -> list[int]:
    """Every frame number from the first key's to the last key's, inclusive.

    Raises :class:`TgsError` when that is more than ``MAX_FRAMES`` frames (before making the list).
    """
    if not keys:
        return []
    fr = [k.frame for k in keys]
    _check_span(min(fr), max(fr))
    return list(range(min(fr), max(fr) + 1))


def _check_span(first: int, last: int, file: str | None = None) -> None:
    if last - first + 1 > MAX_FRAMES:
        raise TgsError(file, None,
                       f"the keyframes span {last - first + 1} frames ({first} to {last}); one run is limited to "
                       f"{MAX_FRAMES} frames: use fewer tweens or split the script")


def keys_from_states(states: Sequence[FrameState], spacing: float = 30.0, tweens: int = 0,
                     file: str | None = None) -> list[CameraKey]:
    """Keyframes (metres) from script states (terrain units); key k is at frame start + k·(tweens+1).

    ``start`` is the first FRend's frame number (InitAnim's start frame, 1
    without InitAnim). A state without a camera position (CamPos never given)
    uses the origin, with a :class:`TgsWarning`.

    Examples
    --------
    >>> keys = keys_from_states([FrameState(frame=1, position=(1.0, 2.0, 3.0), zoom=1.0)] * 2, 30.0, 3)
    >>> [(k.frame, k.position, k.fov) for k in keys][1]
    (5, (30.0, 60.0, 90.0), 90.0)
    """
    if not (spacing > 0 and math.isfinite(spacing)):
        raise TgsError(file, None, f"terrain spacing must be a positive number of metres, got {spacing}")
    if int(tweens) != tweens or tweens < 0:
        raise TgsError(file, None, f"tweens must be a whole number ≥ 0, got {tweens}")
    keys = []
    start = states[0].frame if states else 0
    if states:
        # bounded before any key is made: -n 1000000000 must not build a billion-frame path later
        last = start + (len(states) - 1) * (int(tweens) + 1)
        if last > MAX_FRAME_NUMBER:
            raise TgsError(file, None,
                           f"{len(states)} keyframes from frame {start} with {tweens} tweens end at frame {last}; "
                           f"frame numbers go up to {MAX_FRAME_NUMBER}")
        _check_span(start, last, file)
    for k, s in enumerate(states):
        if not (s.zoom > 0 and math.isfinite(s.zoom)):
            raise TgsError(file, s.line or None, f"zoom must be positive at this FRend, got {s.zoom}")
        if not MIN_ZOOM <= s.zoom <= MAX_ZOOM:
            raise TgsError(file, s.line or None,
                           f"zoom {s.zoom:g} at this FRend is out of range: zoom goes from {MIN_ZOOM:g} to "
                           f"{MAX_ZOOM:g}")
        if s.position is None:
            warnings.warn(TgsWarning(f"{file or 'script'}:{s.line}: no CamPos before this FRend; "
                                     "the camera is placed at the origin"), stacklevel=3)
        p = s.position or (0.0, 0.0, 0.0)
        keys.append(CameraKey(
            frame=start + k * (int(tweens) + 1), position=tuple(float(v) * spacing for v in p),
            heading=s.heading, pitch=s.pitch, bank=s.bank, fov=zoom_to_fov(s.zoom), exposure=s.exposure,
            sun=s.sun, cloud_pos=s.cloud_pos, cloud_vel=s.cloud_vel))
    return keys


def key_to_state(key: CameraKey, spacing: float = 30.0, base: str | None = None,
                 frame: int | None = None) -> FrameState:
    """The script state (terrain units, zoom) of a key, for writing scripts."""
    return FrameState(
        frame=key.frame if frame is None else frame, base=base,
        position=tuple(float(v) / spacing for v in key.position), heading=key.heading, pitch=key.pitch,
        bank=key.bank, zoom=fov_to_zoom(key.fov), exposure=key.exposure, sun=key.sun,
        cloud_pos=key.cloud_pos, cloud_vel=key.cloud_vel)


def load_camera_path(path, spacing: float = 30.0, tweens: int = 0) -> list[CameraKey]:
    """Keyframes of a .tgs script: one per FRend, in world metres.

    Parameters
    ----------
    path : str or PathLike
        The script.
    spacing : float
        Metres per terrain unit (the .ter's SCAL; 30 by default). x, y and z
        are all multiplied by it.
    tweens : int
        Frames to leave between keys: key k gets frame
        ``start + k·(tweens + 1)`` where ``start`` is the first FRend's frame
        (InitAnim's start frame; 1 when the script has no InitAnim).

    Raises
    ------
    TgsError
        The file cannot be read, a line is bad (``file:line: ...``), or the
        script has no FRend.

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "fly.tgs")
    >>> _ = open(p, "w").write('InitAnim "f", 1\\nCamPos 0 0 10\\nFRend\\nCamPos 10 0 10\\nFRend\\n')
    >>> [(k.frame, k.position) for k in load_camera_path(p, tweens=4)]
    [(1, (0.0, 0.0, 300.0)), (6, (300.0, 0.0, 300.0))]
    """
    script = read_script(path)
    for w in list(script.warnings) + state_warnings(script):
        warnings.warn(TgsWarning(str(w)), stacklevel=2)
    states = script.states()
    if not states:
        raise TgsError(script.file, None, "the script has no FRend, so it renders no frame and has no keyframes")
    if tweens and is_cube_view_script(states):
        warnings.warn(TgsWarning(f"{script.file}: its {len(states)} frames are the cube views of one camera position "
                                 "(a skybox script): the frames between them look between two faces"), stacklevel=2)
    return keys_from_states(states, spacing, tweens, script.file)
