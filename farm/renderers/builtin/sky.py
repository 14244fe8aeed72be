"""The sky: Preetham, Shirley and Smits' analytic daylight model (SIGGRAPH 1999), a sun disc, and the sun's colour.

The Perez distribution coefficients and zenith chromaticity are computed once
per render here (numpy); ``sky_radiance`` evaluates a direction inside the
numba kernels. Radiance is scaled from kcd/m² to the renderer's linear units
(``SKY_SCALE``) so that a bright zenith is a few tenths, a sunlit white
surface about one.

Example
-------
>>> p = sky_params(sun_direction(135.0, 30.0), turbidity=3.0)
>>> p.shape
(27,)
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["sun_direction", "sun_colour", "sky_params", "sky_radiance", "SKY_SCALE"]

SKY_SCALE = 0.055  # kcd/m² → renderer units: a clear zenith ≈ 0.3

_PEREZ = np.array(
    [
        # Y: (a T + b) for A..E
        [[0.1787, -1.4630], [-0.3554, 0.4275], [-0.0227, 5.3251], [0.1206, -2.5771], [-0.0670, 0.3703]],
        # x
        [[-0.0193, -0.2592], [-0.0665, 0.0008], [-0.0004, 0.2125], [-0.0641, -0.8989], [-0.0033, 0.0452]],
        # y
        [[-0.0167, -0.2608], [-0.0950, 0.0092], [-0.0079, 0.2102], [-0.0441, -1.6537], [-0.0109, 0.0529]],
    ]
)
_ZX = np.array([[0.00166, -0.00375, 0.00209, 0.0], [-0.02903, 0.06377, -0.03202, 0.00394], [0.11693, -0.21196, 0.06052, 0.25886]])
_ZY = np.array([[0.00275, -0.00610, 0.00317, 0.0], [-0.04214, 0.08970, -0.04153, 0.00516], [0.15346, -0.26756, 0.06670, 0.26688]])


def sun_direction(heading: float, elevation: float) -> np.ndarray:
    """Unit world vector toward the sun (heading clockwise from north, elevation above the horizon, degrees)."""
    h, e = math.radians(heading), math.radians(elevation)
    return np.array([math.sin(h) * math.cos(e), math.cos(h) * math.cos(e), math.sin(e)])


def sun_colour(elevation: float, turbidity: float = 3.0) -> np.ndarray:
    """Linear RGB of direct sunlight after the air mass at ``elevation`` degrees (white at the zenith).

    Air mass from Kasten and Young (1989); extinction per channel grows with turbidity.
    """
    e = max(elevation, -2.0)
    airmass = 1.0 / (math.sin(math.radians(max(e, 0.0))) + 0.50572 * (e + 6.07995) ** -1.6364)
    k = np.array([0.030, 0.065, 0.150]) * (0.6 + 0.15 * turbidity)
    col = np.exp(-k * (airmass - 1.0))
    if elevation < 0.0:
        col *= max(0.0, 1.0 + elevation / 2.0)  # the disc sinks below the horizon
    return col


def sky_params(sun: np.ndarray, turbidity: float = 3.0) -> np.ndarray:
    """Packed parameters for ``sky_radiance``: Perez A..E for Y, x, y (15), zenith Y, x, y (3), sun (3), F(0, θs) for Y, x, y (3), white balance (3)."""
    T = float(np.clip(turbidity, 1.7, 10.0))
    sun = np.asarray(sun, float)
    sun_z = max(float(sun[2]), math.sin(math.radians(0.5)))  # the model is undefined below the horizon
    ts = math.acos(min(sun_z, 1.0))
    coef = _PEREZ[..., 0] * T + _PEREZ[..., 1]  # (3, 5)
    chi = (4.0 / 9.0 - T / 120.0) * (math.pi - 2.0 * ts)
    Yz = (4.0453 * T - 4.9710) * math.tan(chi) - 0.2155 * T + 2.4192
    th = np.array([ts**3, ts**2, ts, 1.0])
    T2 = np.array([T * T, T, 1.0])
    xz = T2 @ _ZX @ th
    yz = T2 @ _ZY @ th
    sun_n = np.array([sun[0], sun[1], sun_z])
    sun_n /= np.linalg.norm(sun_n)
    f0 = np.array([_perez(c, 0.0, ts) for c in coef])
    p = np.concatenate([coef.ravel(), [max(Yz, 0.0), xz, yz], sun_n, f0, [1.0, 1.0, 1.0]]).astype(np.float64)
    # White balance: the model's horizon away from the sun comes out mauve in sRGB; pull it
    # most of the way to neutral (the zenith stays blue, the sun's side stays warm).
    az = math.atan2(sun_n[0], sun_n[1]) + math.pi / 2.0
    e = math.radians(3.0)
    c = np.array(sky_radiance(p, math.sin(az) * math.cos(e), math.cos(az) * math.cos(e), math.sin(e)))
    if np.all(c > 0):
        p[24:27] = 1.0 + 0.8 * (c.mean() / c - 1.0)
    return p


def _perez(c, theta, gamma):
    return (1.0 + c[0] * math.exp(c[1] / max(math.cos(theta), 0.01))) * (
        1.0 + c[2] * math.exp(c[3] * gamma) + c[4] * math.cos(gamma) ** 2
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _perez_nb(p, i, cos_t, gamma, cos_g):
    A = p[5 * i]
    B = p[5 * i + 1]
    C = p[5 * i + 2]
    D = p[5 * i + 3]
    E = p[5 * i + 4]
    return (1.0 + A * math.exp(B / max(cos_t, 0.01))) * (1.0 + C * math.exp(D * gamma) + E * cos_g * cos_g)


@nb.njit(cache=True, error_model="numpy")
def sky_radiance(p, dx, dy, dz):
    """Linear sRGB sky radiance toward the unit direction d (below the horizon: the horizon's colour)."""
    cz = max(dz, 0.0)
    sx = p[18]
    sy = p[19]
    sz = p[20]
    n = math.sqrt(dx * dx + dy * dy + cz * cz)
    if n < 1e-9:  # straight down: the horizon opposite the sun
        dx = -sx
        dy = -sy
        n = math.sqrt(dx * dx + dy * dy) + 1e-30
    cos_g = min(max((dx * sx + dy * sy + cz * sz) / n, -1.0), 1.0)
    gamma = math.acos(cos_g)
    cos_t = cz / n
    Y = p[15] * _perez_nb(p, 0, cos_t, gamma, cos_g) / p[21]
    x = p[16] * _perez_nb(p, 1, cos_t, gamma, cos_g) / p[22]
    y = p[17] * _perez_nb(p, 2, cos_t, gamma, cos_g) / p[23]
    Y *= SKY_SCALE
    X = x / y * Y
    Z = (1.0 - x - y) / y * Y
    r = 3.2404542 * X - 1.5371385 * Y - 0.4985314 * Z
    g = -0.9692660 * X + 1.8760108 * Y + 0.0415560 * Z
    bl = 0.0556434 * X - 0.2040259 * Y + 1.0572252 * Z
    return max(r, 0.0) * p[24], max(g, 0.0) * p[25], max(bl, 0.0) * p[26]


@nb.njit(cache=True, error_model="numpy")
def _octa(dx, dy, dz):
    """Upper-hemisphere direction → [0, 1]² (octahedral map: no trigonometry)."""
    dz = max(dz, 0.0)
    n = abs(dx) + abs(dy) + dz
    u = dx / n
    v = dy / n
    return 0.5 * (u + v + 1.0), 0.5 * (u - v + 1.0)


@nb.njit(cache=True, error_model="numpy")
def sky_table(p, n):
    """(n, n, 3) sky radiance over the upper hemisphere in the octahedral map, for fast lookups."""
    out = np.empty((n, n, 3), np.float32)
    for i in range(n):
        for j in range(n):
            s = (i + 0.5) / n * 2.0 - 1.0
            t = (j + 0.5) / n * 2.0 - 1.0
            u = 0.5 * (s + t)
            v = 0.5 * (s - t)
            z = 1.0 - abs(u) - abs(v)
            if z < 0.0:  # outside the diamond: fold onto the horizon
                z = 0.0
            r, g, b = sky_radiance(p, u, v, z)
            out[i, j, 0] = r
            out[i, j, 1] = g
            out[i, j, 2] = b
    return out


@nb.njit(cache=True, error_model="numpy")
def sky_lookup(T, dx, dy, dz):
    """Bilinear lookup in ``sky_table``'s map (the horizon's colour below it)."""
    n = T.shape[0]
    a, b = _octa(dx, dy, dz)
    fi = min(max(a * n - 0.5, 0.0), n - 1.001)
    fj = min(max(b * n - 0.5, 0.0), n - 1.001)
    i = int(fi)
    j = int(fj)
    wi = fi - i
    wj = fj - j
    r0 = (T[i, j, 0] * (1 - wj) + T[i, j + 1, 0] * wj) * (1 - wi) + (T[i + 1, j, 0] * (1 - wj) + T[i + 1, j + 1, 0] * wj) * wi
    r1 = (T[i, j, 1] * (1 - wj) + T[i, j + 1, 1] * wj) * (1 - wi) + (T[i + 1, j, 1] * (1 - wj) + T[i + 1, j + 1, 1] * wj) * wi
    r2 = (T[i, j, 2] * (1 - wj) + T[i, j + 1, 2] * wj) * (1 - wi) + (T[i + 1, j, 2] * (1 - wj) + T[i + 1, j + 1, 2] * wj) * wi
    return r0, r1, r2
