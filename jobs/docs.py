"""The spec reference (docs/spec.md), generated from the spec's dataclasses (``python -m farm.docs docs/spec.md``).

The reference is never written by hand: every key, type, default and
description comes from the dataclasses and registries the loader uses
(``projections.registry.Registry`` tables: sources, eroders, rigs, formats,
renderers, and each renderer's ``PASSES``).
"""
from __future__ import annotations

import dataclasses
import typing

from projections.image_formats import DEFAULT_PASSES, PASS_DOCS, PASSES

from .schema import describe_type, field_doc, yaml_key
from .spec import TOP_LEVEL_KEYS, CameraSection, ClusterSection, ExecutionSection, Keyframe, IMAGE_EXTENSIONS

__all__ = ["spec_reference"]


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        return "null" if f.default is None else repr(f.default).replace("'", "")
    if f.default_factory is not dataclasses.MISSING:
        return repr(f.default_factory())
    return "**required**"


def _table(cls: type) -> list[str]:
    hints = typing.get_type_hints(cls)
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        doc = field_doc(f) + (" (a path, relative to the spec file)" if f.metadata.get("path") else "")
        cells = (f"`{yaml_key(f)}`", describe_type(hints[f.name]), f"`{_default(f)}`", doc)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return rows


def _dataclass_in(tp: typing.Any) -> tuple[type | None, str]:
    """The dataclass a field holds (directly, optional, or as a list of them) and the key suffix ('' or '[]')."""
    if dataclasses.is_dataclass(tp):
        return tp, ""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple and args and (len(args) == 2 and args[1] is Ellipsis) and dataclasses.is_dataclass(args[0]):
        return args[0], "[]"
    inner = [a for a in args if a is not type(None)]
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)) and len(inner) == 1:
        return _dataclass_in(inner[0])
    return None, ""


def _nested(cls: type, prefix: str, depth: int = 0) -> list[str]:
    """A table for every dataclass-valued key of ``cls`` (``render.style.contours``, ``render.overlays[].style``)."""
    out: list[str] = []
    if depth > 4:
        return out
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        sub, suffix = _dataclass_in(hints[f.name]) if f.init else (None, "")
        if sub is None:
            continue
        key = f"{prefix}.{yaml_key(f)}{suffix}"
        out.extend(["", f"#### `{key}`", "", _first_line(sub), ""] + _table(sub))
        out.extend(_nested(sub, key, depth + 1))
    return out


def _first_line(cls: type) -> str:
    return (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")


def _passes(renderers: typing.Mapping[str, type]) -> list[str]:
    """``render.passes``: every pass, and which formats and renderers can hold or produce it."""
    out = ["", "### `render.passes`", "",
           "A list of pass names, each at most once. `farm validate` refuses a pass the format cannot hold or the "
           "renderer cannot produce, before anything renders.", "",
           "| pass | EXR channels | meaning | formats | renderers |", "|---|---|---|---|---|"]
    for p, channels in PASSES.items():
        formats = ", ".join(f"`{n}`" for n, f in IMAGE_EXTENSIONS.items() if p in f.passes)
        engines = ", ".join(f"`{n}`" for n, cls in renderers.items()
                            if getattr(cls, "PASSES", None) is None or p in cls.PASSES)
        out.append(f"| `{p}` | {' '.join(channels)} | {PASS_DOCS.get(p, '')} | {formats} | {engines} |")
    out.extend(["", "| format | file | holds |", "|---|---|---|"])
    out += [f"| `{n}` | `{f.extension}` | {f.describe()} |" for n, f in IMAGE_EXTENSIONS.items()]
    return out


def spec_reference(renderers: typing.Mapping[str, type]) -> str:
    import projections
    import terrain

    out = ["# Job spec reference", "",
           "Generated from the code by `python -m farm.docs docs/spec.md` — do not edit by hand.", "",
           "## Sections", "", "| section | meaning |", "|---|---|"]
    out += [f"| `{k}` | {v} |" for k, v in TOP_LEVEL_KEYS.items()]

    def registry(title: str, intro: str, table: typing.Mapping[str, type]) -> None:
        out.extend(["", f"## {title}", "", intro])
        for name, cls in table.items():
            out.extend(["", f"### `{name}`", "", _first_line(cls), ""] + _table(cls))
            out.extend(_nested(cls, name))

    out.extend(["", "## `frames`", "", "A frame range: `N`, `A-B` (inclusive), `A-BxS` (every S-th), `A-ByS` (the others), "
                "comma-separated: `0-47`, `0-100x4`, `1,5,9-12`."])
    registry("`terrain`", "One source, as `terrain: {NAME: {...}}`, optionally followed by `erode:` (one model or a list).",
             terrain.SOURCES)
    if terrain.ERODERS:
        registry("`terrain.erode`", "Erosion models, as `erode: {NAME: {...}}` or a list of them.", terrain.ERODERS)
    out.extend(["", "## `camera`", "", _first_line(CameraSection), ""] + _table(CameraSection))
    out.extend(["", "### `camera.keyframes[]`", "", _first_line(Keyframe), ""] + _table(Keyframe))
    registry("`view`", "One rig, as `view: {NAME: {...}}`.", projections.RIGS)
    out.extend(["", "## `render`", "", "`engine` picks the renderer (default `builtin`); `format` is one of "
                + ", ".join(f"`{k}`" for k in IMAGE_EXTENSIONS) + " (default `exr`); `passes` lists what each frame "
                "carries (default " + ", ".join(f"`{p}`" for p in DEFAULT_PASSES) + "); the other keys are the engine's "
                "settings."])
    out.extend(_passes(renderers))
    for name, cls in renderers.items():
        produces = getattr(cls, "PASSES", None)
        can = ("Produces the passes " + ", ".join(f"`{p}`" for p in PASSES if p in produces) + ".") if produces else ""
        out.extend(["", f"### `engine: {name}`", "", " ".join(filter(None, [_first_line(cls), can])), ""] + _table(cls))
        out.extend(_nested(cls, "render"))
    out.extend(["", "## `cluster`", "", _first_line(ClusterSection), ""] + _table(ClusterSection))
    for sub in (ClusterSection.__dataclass_fields__["local"], ClusterSection.__dataclass_fields__["jobqueue"]):
        cls = [a for a in typing.get_args(typing.get_type_hints(ClusterSection)[sub.name]) if a is not type(None)][0]
        out.extend(["", f"### `cluster.{sub.name}`", "", _first_line(cls), ""] + _table(cls))
    out.extend(["", "## `execution`", "", _first_line(ExecutionSection), ""] + _table(ExecutionSection))
    _delivery(out)
    return "\n".join(out) + "\n"


def _delivery(out: list[str]) -> None:
    """``deliver:`` (one table per kind of ``delivery.DELIVERABLES``) and ``qc:`` (docs/delivery.md)."""
    from delivery import DELIVERABLES
    from delivery.qc import QcSettings

    out.extend(["", "## `deliver`", "", "A list of deliverables made from the finished frames, each one kind as its key: "
                + ", ".join(f"`{{{k}: {{...}}}}`" for k in DELIVERABLES) + ". Names are unique; a movie goes to "
                "`deliver/NAME.EXT`, a sequence to the folder `deliver/NAME/` (docs/delivery.md)."])
    for name, cls in DELIVERABLES.items():
        out.extend(["", f"### `deliver[].{name}`", "", _first_line(cls), ""] + _table(cls))
        out.extend(_nested(cls, f"deliver[].{name}"))
    out.extend(["", "## `qc`", "", _first_line(QcSettings), ""] + _table(QcSettings))
