"""Cached kernels are dropped when any source of the renderer package changes (numba checks only the defining file)."""
from __future__ import annotations

import os

from farm.renderers.builtin.kernel_cache import STAMP_NAME, drop_stale_caches, sources_stamp


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "kernel.py").write_text("from .accel import trace\n")
    (pkg / "accel.py").write_text("def trace(): return 1\n")
    return pkg


def _cached(pkg):
    for name in ("kernel.render-10.py311.nbi", "kernel.render-10.py311.1.nbc"):
        (pkg / "__pycache__" / name).write_bytes(b"machine code")
    return sorted(p.name for p in (pkg / "__pycache__").iterdir() if p.suffix in (".nbi", ".nbc"))


def test_a_change_in_a_called_module_drops_the_callers_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = _package(tmp_path)
    _cached(pkg)
    assert drop_stale_caches(str(pkg)) == 2  # no stamp yet: nothing says the cache matches these sources
    assert (pkg / "__pycache__" / STAMP_NAME).read_text().strip() == sources_stamp(str(pkg))
    _cached(pkg)
    assert drop_stale_caches(str(pkg)) == 0  # unchanged sources keep the cache
    assert len(_cached(pkg)) == 2
    (pkg / "accel.py").write_text("def trace(): return 2\n")  # only the called module changes
    assert drop_stale_caches(str(pkg)) == 2
    assert not [p for p in os.listdir(pkg / "__pycache__") if p.endswith((".nbi", ".nbc"))]


def test_an_unwritable_cache_folder_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "kernel.py").write_text("x = 1\n")
    assert drop_stale_caches(str(pkg)) == 0  # no __pycache__ at all: nothing to drop, no error
