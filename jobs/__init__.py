"""Job specs: YAML → validated frozen dataclasses → a pure task graph."""
from __future__ import annotations

from .errors import FrameRangeError, Problem, SpecError, SpecValidationError
from .frames import chunk_frames, format_frames, parse_frames, preview_order
from .graph import Task, TaskGraph
from .plan import camera_path, plan
from .spec import Spec, load_spec, parse_spec

__all__ = [
    "Spec", "load_spec", "parse_spec", "plan", "camera_path", "Task", "TaskGraph",
    "parse_frames", "format_frames", "chunk_frames", "preview_order",
    "SpecError", "SpecValidationError", "FrameRangeError", "Problem",
]
