"""Cameras, rigs, and the assembly of rendered views into dome masters, panoramas and stereo pairs.

Names are imported from their modules on first use (PEP 562), so planning a
job or validating a spec does not load OpenImageIO or compile numba kernels.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "camera": ("Camera", "camera_basis", "basis_to_angles", "direction_to_angles", "fov_to_zoom", "zoom_to_fov"),
    "errors": ("ProjectionError", "ImageIOError"),
    "imageio": ("Image", "read_image", "write_image", "image_spec", "image_format"),
    "rigs": ("View", "Assembly", "RIGS", "MonoRig", "StereoRig", "CubeRig", "FisheyeRig", "EquirectRig",
             "FACES", "face_basis", "face_camera", "face_views", "fisheye_faces"),
    "stitch": ("cube_to_fisheye", "cube_to_equirect", "cube_to_projection", "has_alpha"),
    "remap": ("Remap", "build_remap", "remap_for", "fisheye_remap", "equirect_remap", "MissingFaceError"),
    "proj": ("PROJECTIONS",),
    "proj.base": ("Projection", "Geometry"),
    "proj.cylindrical": ("CylindricalRig",),
    "proj.truncated_fisheye": ("TruncatedFisheyeRig",),
    "sample": ("apply_remap",),
    "stereo": ("StereoWiden", "stereo_widen", "stereo_crop", "exact_zero_parallax"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [name for names in _EXPORTS.values() for name in names]


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'projections' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
