"""The ``deliver:`` and ``qc:`` sections: from finished frames to movies and image sequences.

``deliver:`` is a list; each item names one kind of ``delivery.DELIVERABLES``
(``movie``, ``sequence``) as its key. Beyond each deliverable's own checks
(its ``validate()``: codec, level limits, what this FFmpeg build has), the
job is asked what it can give: the views of each frame's final image (the
assembled dome master or panorama, the render of a mono frame, the two eyes
of a stereo pair) and their size — a deliverable that needs a view the job
does not make is a problem at its YAML path, before anything renders.

Planning (``plan_deliverables``) adds, per deliverable, a ``qc.<name>`` task
over exactly the frames it needs, then for a movie one ``encode.<name>.<NNN>``
task per GOP-aligned chunk (``delivery.plan_chunks``) and ``deliver.<name>``
(join, verify, audio); for a sequence ``deliver.<name>`` writes the folder.
A chunk's fingerprint comes from its own frames only (it waits for the
movie's QC as an ``order_only`` dependency), so a resumed job re-encodes only
the chunks whose frames changed. Deliverables are final outputs under
``deliver/``; chunks are intermediate, kept under ``deliver/.chunks/`` for
the next resume.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from .graph import Task
from .schema import Builder, _Invalid, _show

__all__ = ["FrameImages", "frame_images", "build_deliver", "build_qc", "check_deliverables", "plan_deliverables",
           "deliverable_outputs", "DELIVER_DIR", "CHUNK_DIR"]

#: Where deliverables go, relative to the job's output directory.
DELIVER_DIR = "deliver"
#: Where a movie's encoded chunks wait to be joined (kept for the next resume).
CHUNK_DIR = "deliver/.chunks"
#: Where the picture checks' reports go (``farm.tasks.qc``).
QC_DIR = "qc"


@dataclass(frozen=True)
class FrameImages:
    """What the job makes of each frame, as a deliverable sees it.

    ``views``: the names of the frame's final images (``main`` for an
    assembled projection or a mono frame; ``L`` and ``R`` for a stereo pair;
    the face letters of a cube rig); ``size``: their (width, height);
    ``layout``: the ``projections.Assembly`` of the projection they are in
    (fisheye, equirect, …; None for a perspective camera or a stereo pair),
    for the seam checks; ``linear``: whether the files hold linear light
    (EXR) rather than display colour; ``passes``: what they carry (a
    deliverable needs ``rgb``).
    """

    views: tuple[str, ...]
    size: tuple[int, int] | None
    layout: Any
    linear: bool
    passes: tuple[str, ...] = ("rgb", "alpha")


def frame_images(view_section, render_section, fov: float = 60.0) -> FrameImages:
    """The final images of each frame of a job with this ``view:`` and ``render:``."""
    from projections import Camera
    from projections.image_formats import OUTPUT_FORMATS
    from projections.proj import PROJECTIONS

    rig = view_section.rig
    assembly = rig.assembly()
    linear = OUTPUT_FORMATS[render_section.format].extension.lower() in (".exr",)
    passes = tuple(render_section.passes)
    if assembly is not None and assembly.kind == "stereo_crop":
        return FrameImages(("L", "R"), (assembly.get("width"), assembly.get("height")), None, linear, passes)
    if assembly is not None:
        size = PROJECTIONS[assembly.kind].geometry(assembly).size if assembly.kind in PROJECTIONS else None
        return FrameImages(("main",), tuple(size) if size else None, assembly, linear, passes)
    views = rig.views(Camera(fov=fov))
    sizes = {(v.camera.width, v.camera.height) for v in views}
    return FrameImages(tuple(v.name for v in views), sizes.pop() if len(sizes) == 1 else None, None, linear, passes)


# -- spec -----------------------------------------------------------------------------------------
def build_deliver(b: Builder, value: Any, images: FrameImages | None = None) -> tuple[tuple[str, Any], ...]:
    """``deliver:`` → ((kind, deliverable), …); every item is checked, problems at ``deliver[i]…``.

    With ``images`` (what the job makes of each frame; None when the view or render section is bad)
    each deliverable that built is also checked against it (``check_deliverables``)."""
    from delivery import DELIVERABLES

    if isinstance(value, dict):  # one deliverable given without the list
        value = [value]
    if not isinstance(value, list):
        b.fail("deliver", f"expected a list of deliverables ({', '.join(DELIVERABLES)}), such as "
                          f"[{{movie: {{name: show, codec: hevc}}}}], got {_show(value)}")
        raise _Invalid
    out, ok = [], True
    for i, item in enumerate(value):
        try:
            out.append(b.build_choice(DELIVERABLES, item, f"deliver[{i}]", "deliverable"))
        except _Invalid:
            ok = False
            out.append(None)
    seen: dict[str, int] = {}
    for i, entry in enumerate(out):
        if entry is None:
            continue
        kind, d = entry
        if d.name in seen:
            b.fail(f"deliver[{i}].{kind}.name", f"deliver[{seen[d.name]}] is also named '{d.name}'; each deliverable "
                                                f"needs its own name (it names its file under {DELIVER_DIR}/)")
            ok = False
        else:
            seen[d.name] = i
    if images is not None:
        built = [(i, e) for i, e in enumerate(out) if e is not None]
        ok = check_deliverables(b, [e for _, e in built], images, [i for i, _ in built]) and ok
    if not ok:
        raise _Invalid
    return tuple(out)


def build_qc(b: Builder, value: Any):
    """``qc:`` → ``delivery.qc.QcSettings``."""
    from delivery.qc import QcSettings

    return b.build(QcSettings, value, "qc")


def _views_of(d) -> tuple[str, ...] | None:
    return None if d.views is None else tuple(d.views)


def chosen_views(d, images: FrameImages) -> tuple[str, ...] | str:
    """The views of each frame that deliverable ``d`` uses, or why it cannot be made from ``images``."""
    packing = d.stereo
    views = _views_of(d)
    if views is not None:
        missing = [v for v in views if v not in images.views]
        if missing:
            return (f"the job makes no view {', '.join(repr(v) for v in missing)} (each frame's final images: "
                    f"{_describe(images)})")
        if packing and len(views) != 2:
            return f"stereo packing ({packing}) takes two views (left, right), got {len(views)}"
        if not packing and len(views) != 1:
            return f"a deliverable takes one view per frame, got {len(views)} (give stereo: side_by_side or top_bottom)"
        return views
    if packing:
        if images.views != ("L", "R"):
            return (f"stereo packing ({packing}) needs a stereo job (view: stereo), but each frame's final image is "
                    f"{_describe(images)}")
        return ("L", "R")
    if len(images.views) == 1:
        return images.views
    if images.views == ("L", "R"):
        return ("each frame is a stereo pair: give stereo: side_by_side or top_bottom, or views: [L] for one eye")
    return f"each frame has {len(images.views)} images ({_describe(images)}): name one with views: [NAME]"


def _describe(images: FrameImages) -> str:
    if images.views == ("main",):
        return f"the {images.layout.kind if images.layout is not None else 'mono'} image 'main'"
    return ", ".join(repr(v) for v in images.views)


def check_deliverables(b: Builder, deliver: Sequence[tuple[str, Any]], images: FrameImages,
                       indices: Sequence[int] | None = None) -> bool:
    """What each deliverable needs against what the job renders: the views, and their size for the codec.

    ``indices``: each one's place in the ``deliver:`` list (default 0, 1, …). True when all fit.
    """
    ok = True
    for i, (kind, d) in zip(indices if indices is not None else range(len(deliver)), deliver):
        where = f"deliver[{i}].{kind}"
        if "rgb" not in images.passes:
            b.fail(where, f"the job's frames carry no colour (render.passes: [{', '.join(images.passes)}]): "
                          "a deliverable needs the rgb pass")
            ok = False
            continue
        views = chosen_views(d, images)
        if isinstance(views, str):
            b.fail(f"{where}.{'stereo' if d.stereo and d.views is None else 'views'}", views)
            ok = False
            continue
        if images.size is not None:
            for field, message in d.size_problems(*images.size):
                b.fail(f"{where}.{field}" if field else where, message)
                ok = False
    return ok


# -- planning ---------------------------------------------------------------------------------------
#: A frame's final images: view name → (task id, output path relative to the job's output directory).
Finals = Mapping[int, Mapping[str, tuple[str, str]]]


def deliverable_outputs(kind: str, d, frames: Sequence[int]) -> tuple[str, ...]:
    """The final files of a deliverable, relative to the job's output directory: a movie's file, or a
    sequence's show folder of numbered images (from 0, or by the job's frame numbers)."""
    if kind == "movie":
        return (f"{DELIVER_DIR}/{d.filename()}",)
    numbers = frames if d.number_from == "frame" else range(len(frames))
    return tuple(f"{DELIVER_DIR}/{d.name}/{d.filename(n)}" for n in numbers)


def plan_deliverables(spec, finals: Finals, images: FrameImages, priority: int = 0) -> list[Task]:
    """The QC, encode and deliver tasks of every deliverable of ``spec`` (see the module docstring)."""
    from delivery import plan_chunks

    qc = spec.qc
    if qc is None:
        from delivery.qc import QcSettings

        qc = QcSettings()
    tasks: list[Task] = []
    for i, (kind, d) in enumerate(spec.deliver):
        views = chosen_views(d, images)
        if isinstance(views, str):  # refused when a spec file is read; a Spec built in code may still ask
            from .errors import Problem, SpecValidationError

            raise SpecValidationError([Problem(f"deliver[{i}].{kind}.views", views, spec.file or None)])
        frames = list(spec.frames)
        per_frame = [[finals[f][v] for v in views] for f in frames]
        frame_deps = _unique(tid for images_of in per_frame for tid, _ in images_of)
        frame_paths = tuple(path for images_of in per_frame for _, path in images_of)
        common = {"deliverable": d, "kind": kind, "views": views, "layout": images.layout, "linear": images.linear}
        qc_id = f"qc.{d.name}"
        tasks.append(Task(
            id=qc_id, kind="qc", frame=None,
            params={**common, "qc": qc, "frames": tuple(frames)},
            inputs=frame_paths, outputs=(f"{QC_DIR}/{d.name}.json",), deps=frame_deps, priority=priority,
        ))
        outputs = deliverable_outputs(kind, d, frames)
        audio = getattr(d, "audio", None)
        extra_inputs = (audio,) if audio else ()
        if kind != "movie":
            tasks.append(Task(
                id=f"deliver.{d.name}", kind="deliver", frame=None,
                params={**common, "frames": tuple(frames)},
                inputs=frame_paths, outputs=outputs, deps=(qc_id, *frame_deps), order_only=(qc_id,),
                expect=_sequence_size(d, images), priority=priority,
            ))
            continue
        chunk_ids, chunk_outs = [], []
        # What only the join and its verification use stays out of the chunks' parameters (and so out of
        # their fingerprints): a new audio track or PSNR floor re-joins, it does not re-encode.
        encoding = {**common, "deliverable": _encoding_only(d)}
        for chunk in plan_chunks(frames, d.chunk_frames(), d.gop_frames()):
            chunk_frames = list(chunk.frames)
            deps = _unique(tid for f in chunk_frames for tid, _ in (finals[f][v] for v in views))
            tid = f"encode.{d.name}.{chunk.name}"
            out = f"{CHUNK_DIR}/{d.name}/{d.chunk_filename(chunk)}"
            tasks.append(Task(
                id=tid, kind="encode", frame=None,
                params={**encoding, "frames": tuple(chunk_frames), "first": chunk.start},
                inputs=tuple(finals[f][v][1] for f in chunk_frames for v in views), outputs=(out,),
                deps=(qc_id, *deps), order_only=(qc_id,), intermediate=True, priority=priority,
            ))
            chunk_ids.append(tid)
            chunk_outs.append(out)
        tasks.append(Task(
            id=f"deliver.{d.name}", kind="deliver", frame=None,
            params={**common, "frames": tuple(frames), "chunks": len(chunk_outs)},
            inputs=tuple(chunk_outs) + frame_paths + extra_inputs, outputs=outputs,
            deps=(*chunk_ids, *frame_deps), priority=priority,
        ))
    return tasks


def _encoding_only(movie):
    """The movie's settings as a chunk's encode sees them: no audio, the default verification."""
    import dataclasses

    defaults = {f.name: f.default for f in dataclasses.fields(movie)}
    return dataclasses.replace(movie, audio=None, check_every=defaults["check_every"], min_psnr=defaults["min_psnr"])


def _sequence_size(d, images: FrameImages) -> tuple[int, int] | None:
    return tuple(d.output_size(*images.size)) if images.size is not None else None


def _unique(ids) -> tuple[str, ...]:
    return tuple(dict.fromkeys(ids))

