"""Terragen Classic scripts (.tgs): the script model, camera keyframes and their interpolation, tgs_interp.

Example
-------
>>> from tgs import CameraKey, interpolate_path
>>> keys = [CameraKey(1, (0.0, 0.0, 0.0)), CameraKey(3, (2.0, 0.0, 0.0))]
>>> interpolate_path(keys, [2])[0].position
(1.0, 0.0, 0.0)
"""
from __future__ import annotations

from .errors import ScriptWarning, TgsError, TgsOptionError, TgsParseError, TgsWarning, TgsWriteError
from .interp import Image, InterpOptions, InterpResult, plan_interp, tgs_interp, write_interp
from .keyframes import (CameraKey, interpolate_path, interpolate_subframes, key_to_state, keys_from_states,
                        load_camera_path, shutter_poses, tween_frames)
from .script import Blank, Command, Comment, Script, format_number, parse_script, read_script
from .state import FrameState, run_script, script_from_states, state_warnings
from .views import CUBE_ORDER, cube_faces, face_angles, is_cube_view_script, rig_basis, stereo_widen, view_angles

__all__ = [
    "TgsError", "TgsParseError", "TgsWriteError", "TgsOptionError", "TgsWarning", "ScriptWarning",
    "CameraKey", "interpolate_path", "interpolate_subframes", "load_camera_path", "keys_from_states", "key_to_state",
    "shutter_poses", "tween_frames",
    "Script", "Command", "Comment", "Blank", "parse_script", "read_script", "format_number",
    "FrameState", "run_script", "script_from_states", "state_warnings",
    "InterpOptions", "InterpResult", "Image", "plan_interp", "write_interp", "tgs_interp",
    "CUBE_ORDER", "cube_faces", "face_angles", "rig_basis", "view_angles", "stereo_widen", "is_cube_view_script",
]
