"""The studio: a local web page to sketch terrain and plan flights over the same library (issue 16).

:class:`~studio.session.Session` holds the sketch (a replayable stroke list over
:class:`terrain.sketch.Sketch`), the noise and the flight's keyframes;
:mod:`studio.server` serves the page and its JSON API on 127.0.0.1 behind a token;
:mod:`studio.exports` writes what ``farm terrain sketch``, ``farm run`` and Terragen
read back. ``farm studio`` (farm/cli/studio.py) starts it all; see docs/studio.md.
"""
from __future__ import annotations

from projections.registry import lazy_exports

_EXPORTS = {
    "errors": ("StudioError", "StudioInputError", "SaveNameError"),
    "session": ("Session", "BaseTerrain", "FlightPlan"),
    "server": ("Server", "make_app"),
    "start": ("open_session",),
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
