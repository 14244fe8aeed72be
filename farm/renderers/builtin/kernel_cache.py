"""Numba's on-disk cache checks only the file that defines a kernel, so dropping it when any kernel source changes.

A kernel in kernel.py that inlines accel.py's traversal keeps running the old traversal from its cached
machine code after accel.py alone changes (seen: a 4 cm error in the detail tests). Numba's index holds
the defining file's time and size, not those of the modules it calls. So the package keeps a stamp of
all its sources beside numba's cache files, and the first import after any source changed deletes the
package's cached kernels; they compile again on first use.
"""
from __future__ import annotations

import glob
import hashlib
import os

__all__ = ["sources_stamp", "drop_stale_caches"]

_HERE = os.path.dirname(os.path.abspath(__file__))
STAMP_NAME = "tgsfarm-kernels.stamp"


def sources_stamp(package_dir: str = _HERE) -> str:
    """A hash of every Python source of the package (names and contents)."""
    h = hashlib.sha256()
    for path in sorted(glob.glob(os.path.join(package_dir, "*.py"))):
        h.update(os.path.basename(path).encode() + b"\0")
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def _cache_dirs(package_dir: str) -> list[str]:
    dirs = [os.path.join(package_dir, "__pycache__")]
    custom = os.environ.get("NUMBA_CACHE_DIR")
    if custom:  # numba mirrors the source tree under it
        dirs.append(os.path.join(custom, os.path.abspath(package_dir).lstrip(os.sep)))
    return dirs


def drop_stale_caches(package_dir: str = _HERE) -> int:
    """Delete the package's numba cache files when its sources changed since the stamp; the number deleted.

    Never raises: a cache folder that cannot be written (an installed package owned by another user)
    is left as it is.
    """
    stamp = sources_stamp(package_dir)
    removed = 0
    for folder in _cache_dirs(package_dir):
        stamp_path = os.path.join(folder, STAMP_NAME)
        try:
            with open(stamp_path, encoding="ascii") as f:
                if f.read().strip() == stamp:
                    continue
        except OSError:
            pass
        if not os.path.isdir(folder):
            continue
        for path in glob.glob(os.path.join(folder, "*.nbi")) + glob.glob(os.path.join(folder, "*.nbc")):
            try:
                os.remove(path)
                removed += 1
            except OSError:
                pass
        try:
            from projections.files import atomic_write_text

            atomic_write_text(stamp_path, stamp + "\n")
        except OSError:
            pass
    return removed
