"""The viewer of ``farm report``: static files (viewer.js, viewer.css, viewer.html) inlined into the page.

Read with :func:`asset`; ``farm.report`` fills in the frames and the layout.
"""
from __future__ import annotations

import functools
import os

__all__ = ["asset"]


@functools.lru_cache(maxsize=None)
def asset(name: str) -> str:
    """The text of one of this folder's static files."""
    with open(os.path.join(os.path.dirname(__file__), name), encoding="utf-8") as fh:
        return fh.read()
