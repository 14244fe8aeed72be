"""Cameras, rigs, and the assembly of rendered views into dome masters, panoramas and stereo pairs."""
from __future__ import annotations

from .camera import Camera, basis_to_angles, camera_basis, direction_to_angles, fov_to_zoom, zoom_to_fov
from .errors import ImageIOError, ProjectionError
from .imageio import Image, image_format, image_spec, read_image, write_image
from .rigs import (
    FACES, RIGS, Assembly, CubeRig, EquirectRig, FisheyeRig, MonoRig, StereoRig, View,
    face_basis, face_camera, fisheye_faces,
)
from .remap import MissingFaceError, Remap, equirect_remap, fisheye_remap
from .sample import apply_remap
from .stitch import cube_to_equirect, cube_to_fisheye, has_alpha
from .stereo import StereoWiden, exact_zero_parallax, stereo_crop, stereo_widen

__all__ = [
    "Camera", "camera_basis", "basis_to_angles", "direction_to_angles", "fov_to_zoom", "zoom_to_fov",
    "ProjectionError", "ImageIOError",
    "Image", "read_image", "write_image", "image_spec", "image_format",
    "View", "Assembly", "RIGS", "MonoRig", "StereoRig", "CubeRig", "FisheyeRig", "EquirectRig",
    "FACES", "face_basis", "face_camera", "fisheye_faces",
    "cube_to_fisheye", "cube_to_equirect", "has_alpha", "Remap", "fisheye_remap", "equirect_remap",
    "apply_remap", "MissingFaceError",
    "StereoWiden", "stereo_widen", "stereo_crop", "exact_zero_parallax",
]
