"""Planning: a Spec becomes a TaskGraph. Pure — no dask, no files written.

Per frame: the frame's terrain task (one for the whole job, or one per frame
for per-frame sources such as morphs), one render task per view of the rig,
and, for rigs that assemble (every projection of ``projections.PROJECTIONS``, stereo crop), one assembly
task that depends only on that frame's views — so finished frames appear
while others are still rendering.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Sequence

from projections import Camera

from .graph import Task, TaskGraph
from .spec import Spec, terrain_spacing

__all__ = ["plan", "camera_path", "frame_cameras"]


def camera_path(spec: Spec) -> list:
    """One ``tgs.CameraKey`` per frame of the spec (interpolated between keyframes)."""
    import tgs

    cam = spec.camera
    return list(tgs.interpolate_path(_path_keys(spec), spec.frames, method=cam.interpolation,
                                     constant_speed=cam.constant_speed))


def _path_keys(spec: Spec) -> list:
    """The camera path's keyframes (``tgs.CameraKey``, terrain metres): the script's or the spec's own."""
    import tgs

    cam = spec.camera
    if cam.tgs:
        keys = tgs.load_camera_path(cam.tgs, spacing=terrain_spacing(spec.terrain.source), tweens=cam.tweens)
    else:
        positions = _keyframe_positions(spec)
        keys = [
            tgs.CameraKey(
                frame=k.frame,
                position=position,
                heading=k.heading,
                pitch=k.pitch,
                bank=k.bank,
                fov=k.fov if k.fov is not None else (_zoom_fov(k.zoom) if k.zoom is not None else cam.fov),
            )
            for k, position in zip(cam.keyframes, positions)
        ]
    return keys


def _shutter_views(spec: Spec, keys: list, frame: int, camera: Camera, views) -> tuple:
    """The rig's views with motion blur (``render.shutter`` of a renderer with samples across it): each view's
    camera carries its poses at the samples' times (``projections.rays.shutter_times``) on the keyframe
    path, found by building the rig's views from the rig's camera at each time, so every eye and face moves as
    the rig does. A view that does not move keeps its plain camera (it renders as without blur)."""
    import tgs
    from projections.rays import motion_camera, shutter_times

    settings = spec.render.renderer
    shutter, samples = float(getattr(settings, "shutter", 0.0) or 0.0), int(getattr(settings, "samples", 1))
    if shutter <= 0.0 or samples < 2:
        return views
    cam = spec.camera
    at = tgs.interpolate_subframes(keys, frame, shutter_times(samples, shutter), method=cam.interpolation,
                                   constant_speed=cam.constant_speed)
    rigs = [spec.view.rig.views(camera.replace(position=tuple(k.position), heading=k.heading, pitch=k.pitch,
                                               bank=k.bank)) for k in at]
    out = []
    for i, view in enumerate(views):
        poses = [(r[i].camera.position, r[i].camera.heading, r[i].camera.pitch, r[i].camera.bank) for r in rigs]
        moving = motion_camera(view.camera, poses)
        out.append(view if not moving.motion else replace(view, camera=moving))
    return tuple(out)


def _keyframe_positions(spec: Spec) -> list[tuple[float, float, float]]:
    """Inline keyframes' positions in terrain metres: geo ones ([lon, lat, alt]) through the terrain's georef."""
    cam = spec.camera
    out = [tuple(float(v) for v in k.position) for k in cam.keyframes]
    geo = cam.geo_keyframes()
    if geo:
        from terrain.geo import lonlat_to_local

        georef = spec.terrain.source.georef()  # the files' headers only
        for i in geo:
            lon, lat, alt = out[i]
            x, y = lonlat_to_local(georef, lon, lat)
            out[i] = (float(x), float(y), alt)
    return out


def _zoom_fov(zoom: float) -> float:
    from projections import zoom_to_fov

    return zoom_to_fov(zoom)


def frame_cameras(spec: Spec) -> list[tuple[int, Camera, object]]:
    """(frame, camera, key) for every frame; the camera's size is set by the rig's views."""
    out = []
    for frame, key in zip(spec.frames, camera_path(spec)):
        camera = Camera(position=tuple(key.position), heading=key.heading, pitch=key.pitch,
                        bank=key.bank, fov=key.fov, width=1, height=1)
        out.append((frame, camera, key))
    return out


def _cloud_offsets(spec: Spec, cameras) -> dict[int, tuple[float, float]]:
    """frame → the cloud deck's position (metres) from the script's CloudPos/CloudVel, for a renderer with
    clouds and a camera from a script (farm/renderers/builtin/clouds.py); frame f of a job with N tweens is
    Terragen frame start + (f − start)/(N + 1)."""
    cam = spec.camera
    if not cam.tgs or getattr(spec.render.renderer, "clouds", None) is None:
        return {}
    import math

    import tgs

    spacing = terrain_spacing(spec.terrain.source)
    start = tgs.load_camera_path(cam.tgs, spacing=spacing, tweens=cam.tweens)[0].frame
    out = {}
    for frame, _camera, key in cameras:
        if key.cloud_pos is None and key.cloud_vel is None:
            continue
        # CloudPos: the deck at Terragen frame 0; CloudVel (speed, heading): its travel per frame (terrain units)
        x, y = key.cloud_pos or (0.0, 0.0)
        speed, heading = key.cloud_vel or (0.0, 0.0)
        n = start + (frame - start) / (cam.tweens + 1)
        h = math.radians(heading)
        out[frame] = (float((x + n * speed * math.sin(h)) * spacing), float((y + n * speed * math.cos(h)) * spacing))
    return out


def plan(spec: Spec) -> TaskGraph:
    """The task graph of a spec; the same spec always gives the same graph.

    Example
    -------
    >>> graph = plan(spec)                       # doctest: +SKIP
    >>> graph.counts()                           # doctest: +SKIP
    {'terrain': 1, 'render': 48}
    """
    name, ext = spec.name, spec.render.extension
    rig = spec.view.rig
    assembly = rig.assembly()
    frames = list(spec.frames)
    tasks: list[Task] = []
    prio = spec.execution.priority
    # With qc: {requeue: true} the task that makes a frame's final image checks it (farm.tasks.qc.frame_qc);
    # without, the frames' checks change nothing there, so editing qc: re-renders nothing.
    frame_qc = {"qc": spec.qc} if spec.qc is not None and spec.qc.requeue else {}

    def terrain_task(index: int | None, frame: int | None) -> Task:
        per_frame = index is not None
        # mu follows the frame number, so '1,5,9-12' morphs at the pace of its frames
        first, last = min(frames), max(frames)
        mu = ((frame - first) / (last - first) if last > first else 0.0) if per_frame else None
        tid = f"terrain.{frame:04d}" if per_frame else "terrain"
        out = f"terrain/{name}.{frame:04d}.exr" if per_frame else f"terrain/{name}.exr"
        return Task(
            id=tid, kind="terrain", frame=frame,
            params={"source": spec.terrain.source, "erode": spec.terrain.erode, "mu": mu},
            inputs=tuple(_source_inputs(spec.terrain.source)), outputs=(out,), intermediate=True, priority=prio,
        )

    finals: dict[int, dict[str, tuple[str, str]]] = {}  # frame → view → (task, path): what deliverables read
    shared = None
    if not spec.terrain.per_frame:
        shared = terrain_task(None, None)
        tasks.append(shared)

    # the files a renderer reads besides the terrain (overlays, orthophoto, colour map): a changed one renders again
    renderer_inputs = tuple(getattr(spec.render.renderer, "inputs", tuple)())
    cameras = frame_cameras(spec)
    clouds_at = _cloud_offsets(spec, cameras)
    keys = _path_keys(spec) if getattr(spec.render.renderer, "shutter", 0.0) else None  # for motion blur
    for index, (frame, camera, key) in enumerate(cameras):
        terrain = terrain_task(index, frame) if spec.terrain.per_frame else shared
        if spec.terrain.per_frame:
            tasks.append(terrain)
        views = rig.views(camera)
        if keys is not None:
            views = _shutter_views(spec, keys, frame, camera, views)
        render_ids, render_outs = [], []
        for view in views:
            if assembly is None:
                suffix = "" if view.name == "main" else f".{view.name}"
                out = f"{name}.{frame:04d}{suffix}.{ext}"
            else:
                out = f"views/{name}.{frame:04d}.{view.name}.exr"
            tid = f"render.{frame:04d}.{view.name}"
            tasks.append(Task(
                id=tid, kind="render", frame=frame,
                params={"engine": spec.render.engine, "renderer": spec.render.renderer, "camera": view.camera,
                        "view": view.name, "sun": getattr(key, "sun", None), "passes": spec.render.passes,
                        **({"clouds": clouds_at[frame]} if frame in clouds_at else {}),
                        **(frame_qc if assembly is None else {})},
                inputs=terrain.outputs + renderer_inputs, outputs=(out,), deps=(terrain.id,),
                intermediate=assembly is not None, expect=(view.camera.width, view.camera.height), priority=prio,
            ))
            render_ids.append(tid)
            render_outs.append(out)
            if assembly is None and spec.deliver:
                finals.setdefault(frame, {})[view.name] = (tid, out)
        if assembly is not None:
            outs = _assembly_outputs(assembly, name, frame, ext)
            tasks.append(Task(
                id=f"assemble.{frame:04d}", kind="assemble", frame=frame,
                params={"assembly": assembly, "views": tuple(v.name for v in views),
                        "keep_inputs": bool(assembly.get("keep_faces", True)), "passes": spec.render.passes,
                        **frame_qc},
                inputs=tuple(render_outs), outputs=outs, deps=tuple(render_ids),
                expect=_assembly_size(assembly), priority=prio + 1,
            ))
            if spec.deliver:
                names = ("L", "R") if assembly.kind == "stereo_crop" else ("main",)
                finals[frame] = {v: (f"assemble.{frame:04d}", o) for v, o in zip(names, outs)}
    if spec.deliver:
        from .deliver import frame_images, plan_deliverables

        fovs = [c.fov for _, c, _ in cameras] or [60.0]
        tasks += plan_deliverables(spec, finals, frame_images(spec.view, spec.render, min(fovs)), prio)
    return TaskGraph(tuple(tasks), name=name, meta={"spec": spec.file, "frames": len(frames)})


def _source_inputs(source) -> Sequence[str]:
    inputs = getattr(source, "inputs", None)
    return tuple(inputs()) if callable(inputs) else ()


def _assembly_outputs(assembly, name: str, frame: int, ext: str) -> tuple[str, ...]:
    if assembly.kind == "stereo_crop":
        return (f"{name}.{frame:04d}.L.{ext}", f"{name}.{frame:04d}.R.{ext}")
    return (f"{name}.{frame:04d}.{ext}",)


def _assembly_size(assembly) -> tuple[int, int] | None:
    from projections.proj import PROJECTIONS

    if assembly.kind in PROJECTIONS:  # each projection says its output's (width, height)
        return PROJECTIONS[assembly.kind].geometry(assembly).size
    width, height = assembly.get("width"), assembly.get("height")
    return (width, height) if width and height else None
