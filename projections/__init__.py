"""Cameras, rigs, and the assembly of rendered views into dome masters, panoramas and stereo pairs.

Names are imported from their modules on first use (PEP 562), so planning a
job or validating a spec does not load OpenImageIO or compile numba kernels.
"""
from __future__ import annotations

from .registry import lazy_exports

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
    "rays": ("RayImage", "RayCamera"),
    "ods": ("OdsRig", "OdsFisheyeRig"),
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
