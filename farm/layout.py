"""Where a job keeps its state inside its output directory: one namespace per job.

``OUTPUT/.farm/<namespace>/`` holds one job's journal, its planned graph, its
lock and the records its workers commit. The namespace of ``farm run`` is the
spec's name; each ``farm stitch`` invocation gets its own (``stitch-<hash>``),
so two jobs writing into one folder never share task ids. A journal written
before namespaces existed (``OUTPUT/.farm/journal.jsonl``) is the legacy
namespace ``""``.
"""
from __future__ import annotations

import os
import re

__all__ = ["STATE_DIR", "JOURNAL_NAME", "GRAPH_NAME", "LOCK_NAME", "COMMITS_DIR", "state_dir", "namespaces",
           "valid_namespace", "stitch_namespace"]

STATE_DIR = ".farm"
JOURNAL_NAME = "journal.jsonl"
GRAPH_NAME = "graph.jsonl"
LOCK_NAME = "lock"
COMMITS_DIR = "commits"

_NAMESPACE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")


def valid_namespace(name: str) -> bool:
    return bool(_NAMESPACE.match(name)) and name not in (COMMITS_DIR,)


def state_dir(root: str, namespace: str) -> str:
    """``root/.farm/<namespace>`` (``root/.farm`` for the legacy namespace ``""``)."""
    if namespace and not valid_namespace(namespace):
        raise ValueError(f"not a job namespace: {namespace!r}")
    return os.path.join(root, STATE_DIR, namespace) if namespace else os.path.join(root, STATE_DIR)


def namespaces(root: str) -> list[str]:
    """The namespaces that hold a journal or a graph under ``root`` (``""`` for a legacy journal), sorted."""
    base = os.path.join(root, STATE_DIR)
    out = []
    if os.path.exists(os.path.join(base, JOURNAL_NAME)):
        out.append("")
    try:
        entries = sorted(os.listdir(base))
    except OSError:
        return out
    for name in entries:
        d = os.path.join(base, name)
        if valid_namespace(name) and (os.path.exists(os.path.join(d, JOURNAL_NAME))
                                      or os.path.exists(os.path.join(d, GRAPH_NAME))):
            out.append(name)
    return out


def stitch_namespace(graph) -> str:
    """``stitch-<8 hex>`` of a stitch graph's outputs and inputs: the same stitch run again finds its own
    state, and a different stitch into the same folder never shares task ids with it."""
    import hashlib

    h = hashlib.sha1()
    for t in graph.tasks:
        h.update(repr((t.outputs, t.inputs)).encode())
    return f"stitch-{h.hexdigest()[:8]}"
