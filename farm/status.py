"""Where a job stands, from its journal (and planned graph) alone: safe to read while it runs.

``job_status(OUTPUT)`` replays ``OUTPUT/.farm/journal.jsonl`` as another
process appends to it and, when the driver wrote it, ``OUTPUT/.farm/graph.json``
(the planned graph: the total, and which tasks have not started). It never
writes anything, never talks to dask, and needs no spec.

States are those of the latest run: a ``run`` event starts a new one, and what
an earlier run left failed, blocked or unfinished counts as pending again until
the new run says otherwise (resume redoes it). A task submitted and not
finished is running while the driving process lives, pending once it is gone.

Example
-------
>>> st = job_status("renders/flight")                   # doctest: +SKIP
>>> st.counts["done"], st.frames_range, st.driver       # doctest: +SKIP
(48, '0-47', 'finished')
"""
from __future__ import annotations

import json
import os
import re
import socket
import time
from dataclasses import asdict, dataclass, field

from jobs.frames import format_frames

from .errors import FarmError
from .journal import STATE_DIR, Journal
from .verify import FileRecord

__all__ = ["job_status", "format_status", "JobStatus", "TaskState", "Execution", "FailedAttempt", "Failure", "RunInfo",
           "NoJobError", "GRAPH_NAME", "STATES"]

GRAPH_NAME = "graph.json"
STATES = ("done", "failed", "running", "pending", "blocked")
# Process start times are rounded; a driver started this long after its own run event cannot be it.
_PID_SLACK_S = 2.0


class NoJobError(FarmError):
    """The directory holds neither a journal nor a planned graph: no job has run there."""

    retryable = False

    def __init__(self, root: str):
        super().__init__(f"{root}: no farm journal ({STATE_DIR}/journal.jsonl) here; is it a job's output directory?")
        self.root = root

    def __reduce__(self):
        return (type(self), (self.root,))


@dataclass(frozen=True)
class TaskState:
    """One task as the latest run sees it; ``outputs`` are the journaled files of its last success."""

    id: str
    kind: str
    frame: int | None
    state: str
    attempts: int = 0
    intermediate: bool = False
    planned: tuple[str, ...] = ()
    outputs: tuple[FileRecord, ...] = ()
    worker: str | None = None
    error: str | None = None


@dataclass(frozen=True)
class Execution:
    """One finished execution of a task (a ``done`` event): who ran it, from when to when."""

    task: str
    kind: str
    frame: int | None
    worker: str | None
    start: float
    end: float
    run: int

    @property
    def seconds(self) -> float:
        return self.end - self.start


@dataclass(frozen=True)
class FailedAttempt:
    """One ``failed`` event: an attempt that raised (``final``: no retry followed in its run)."""

    task: str
    kind: str
    worker: str | None
    time: float
    run: int
    error: str
    final: bool


@dataclass(frozen=True)
class Failure:
    """A task that failed for good in the latest run, with its last error and its logs (paths that exist)."""

    task: str
    kind: str
    frame: int | None
    attempts: int
    error: str
    log: str | None
    render_log: str | None
    time: float | None


@dataclass(frozen=True)
class RunInfo:
    """One ``farm run`` of the job: its driver and how it ended (``end`` None: no end record yet)."""

    index: int
    start: float
    end: float | None
    pid: int | None
    host: str | None
    tasks: int | None
    todo: int | None
    interrupted: bool | None


@dataclass(frozen=True)
class JobStatus:
    """Everything ``farm status`` and ``farm report`` say about a job; see ``job_status``.

    ``driver`` is ``running``, ``finished``, ``interrupted``, ``stopped`` (no
    end record and the process is gone: killed), ``unknown`` (it ran on another
    host) or ``not started``. ``eta`` (seconds) is None unless the driver runs
    and a task has finished.
    """

    root: str
    name: str
    now: float
    driver: str
    pid: int | None
    alive: bool | None
    started: float | None
    ended: float | None
    elapsed: float | None
    eta: float | None
    mean_task_seconds: float | None
    slots: int
    total: int
    counts: dict
    by_kind: dict
    frames: tuple[int, ...]
    frames_done: tuple[int, ...]
    frames_failed: tuple[int, ...]
    failures: tuple[Failure, ...]
    failed_attempts: int
    workers: tuple[str, ...]
    by_worker: dict
    runs: tuple[RunInfo, ...]
    executions: tuple[Execution, ...] = field(repr=False, default=())
    failed_events: tuple[FailedAttempt, ...] = field(repr=False, default=())
    tasks: tuple[TaskState, ...] = field(repr=False, default=())
    graph: bool = False
    warnings: tuple[str, ...] = ()

    @property
    def frames_range(self) -> str:
        return format_frames(self.frames_done)

    @property
    def finished(self) -> bool:
        """True when every task is done."""
        return self.total > 0 and self.counts.get("done", 0) == self.total

    def to_dict(self, tasks: bool = False) -> dict:
        """Plain JSON values (``--json``); per-task states and executions only when ``tasks``."""
        out = asdict(self)
        out["frames_done_range"] = self.frames_range
        out["frames_failed_range"] = format_frames(self.frames_failed)
        out["finished"] = self.finished
        out.pop("frames")
        out["frames_total"] = len(self.frames)
        if not tasks:
            out.pop("tasks")
            out.pop("executions")
            out.pop("failed_events")
        return out


@dataclass
class _Task:  # the mutable record while replaying
    id: str
    kind: str
    frame: int | None
    intermediate: bool
    planned: tuple[str, ...] = ()
    state: str = "pending"
    attempts: int = 0
    outputs: tuple[FileRecord, ...] = ()
    worker: str | None = None
    error: str | None = None
    log: str | None = None
    failed_at: float | None = None


def job_status(root: str, now: float | None = None) -> JobStatus:
    """The state of the job in output directory ``root``, from its journal and planned graph.

    Example
    -------
    >>> st = job_status("renders/flight")            # doctest: +SKIP
    >>> print(format_status(st))                     # doctest: +SKIP
    """
    root = os.path.abspath(root)
    now = time.time() if now is None else float(now)
    journal = Journal(root)
    events = journal.events()
    warnings: list[str] = []
    planned, graph_name = _read_graph(root, warnings)
    if not events and planned is None:
        raise NoJobError(root)

    tasks: dict[str, _Task] = {}
    if planned is not None:
        for t in planned:
            tasks[t.id] = t
    name = ""
    runs: list[dict] = []
    executions: list[Execution] = []
    attempts_failed: list[FailedAttempt] = []
    stale: set[str] = set()

    def get(tid: str) -> _Task | None:
        if tid in tasks:
            return tasks[tid]
        if planned is not None:  # a task of an older graph (the spec changed since)
            stale.add(tid)
            return None
        kind, frame = _guess(tid)
        tasks[tid] = _Task(tid, kind, frame, kind == "terrain")
        return tasks[tid]

    for e in events:
        kind = e.get("event")
        if kind == "run":
            name = e.get("graph") or name
            runs.append({"start": e.get("time"), "pid": e.get("pid"), "host": e.get("host"), "tasks": e.get("tasks"),
                         "todo": e.get("todo"), "end": None, "interrupted": None})
            for t in tasks.values():
                if t.state in ("running", "failed", "blocked"):
                    t.state = "pending"
            continue
        if kind == "end":
            if runs:
                runs[-1]["end"], runs[-1]["interrupted"] = e.get("time"), bool(e.get("interrupted"))
            for t in tasks.values():
                if t.state == "running":
                    t.state = "pending"
            continue
        tid = e.get("task")
        if tid is None or (t := get(tid)) is None:
            continue
        if kind == "submit":
            t.state, t.attempts = "running", int(e.get("attempt", t.attempts + 1))
        elif kind == "done":
            t.state, t.worker, t.error = "done", e.get("worker"), None
            t.outputs = tuple(FileRecord(str(o.get("path")), int(o.get("size") or 0), str(o.get("sha256") or ""))
                              for o in e.get("outputs", ()) if isinstance(o, dict) and o.get("path"))
            start, end = e.get("start"), e.get("end")
            if isinstance(start, (int, float)) and isinstance(end, (int, float)):
                executions.append(Execution(tid, t.kind, t.frame, t.worker, float(start), float(end), max(0, len(runs) - 1)))
        elif kind == "failed":
            t.error, t.log = e.get("error"), e.get("log")
            t.failed_at = e.get("end", e.get("time"))
            t.worker = e.get("worker", t.worker)
            if isinstance(t.failed_at, (int, float)):
                attempts_failed.append(FailedAttempt(tid, t.kind, e.get("worker"), float(t.failed_at), max(0, len(runs) - 1),
                                                     str(t.error or "failed"), bool(e.get("final", True))))
            # A failure that is not final is retried at once: the task is still under way.
            t.state = "failed" if e.get("final", True) else "running"
        elif kind == "blocked":
            t.state, t.error = "blocked", f"blocked by {e.get('by')}"
        elif kind == "invalid":
            t.state, t.error = "pending", e.get("reason")

    last = runs[-1] if runs else None
    driver, alive = _driver(last)
    if alive is False:
        for t in tasks.values():
            if t.state == "running":  # its driver is gone: nobody will finish it
                t.state = "pending"
    if planned is None:
        _mark_assembled_views(tasks)
    if stale:
        warnings.append(f"{len(stale)} journaled tasks are not in the planned graph (an older spec)")

    total = len(tasks)
    if planned is None and last and isinstance(last.get("tasks"), int):
        total = max(total, last["tasks"])  # tasks never journaled are pending
    counts = {s: 0 for s in STATES}
    by_kind: dict[str, dict[str, int]] = {}
    for t in tasks.values():
        counts[t.state] += 1
        k = by_kind.setdefault(t.kind, {s: 0 for s in STATES})
        k[t.state] += 1
    counts["pending"] += total - len(tasks)

    frames, frames_done, frames_failed = _frames(tasks.values())
    started = last["start"] if last else None
    ended = last["end"] if last else None
    if started is None:
        elapsed = None
    elif ended is not None:
        elapsed = ended - started
    else:
        elapsed = (now if alive is not False else max(_last_time(events), started)) - started
    current = [x for x in executions if x.run == len(runs) - 1] or executions
    slots = _max_overlap(current)
    mean = sum(x.seconds for x in current) / len(current) if current else None
    eta = None
    if driver in ("running", "unknown") and current:
        eta = _eta(tasks.values(), current, slots, total - len(tasks))
    failures = tuple(
        Failure(t.id, t.kind, t.frame, t.attempts, t.error or "failed", *_logs(root, t), t.failed_at)
        for t in sorted(tasks.values(), key=lambda t: (t.frame is None, t.frame or 0, t.id)) if t.state == "failed"
    )
    workers = tuple(sorted({x.worker for x in executions + attempts_failed if x.worker}, key=_natural))
    latest = max(0, len(runs) - 1)
    by_worker = {w: {"done": sum(x.worker == w and x.run == latest for x in executions),
                     "failed": sum(f.worker == w and f.run == latest for f in attempts_failed)} for w in workers}
    return JobStatus(
        root=root, name=name or graph_name or os.path.basename(root), now=now, driver=driver,
        pid=last["pid"] if last else None, alive=alive, started=started, ended=ended, elapsed=elapsed, eta=eta,
        mean_task_seconds=mean, slots=slots, total=total, counts=counts,
        by_kind={k: by_kind[k] for k in sorted(by_kind, key=_kind_order)}, frames=frames, frames_done=frames_done,
        frames_failed=frames_failed, failures=failures, failed_attempts=len(attempts_failed), workers=workers,
        by_worker={w: n for w, n in by_worker.items() if n["done"] or n["failed"]},
        runs=tuple(RunInfo(i, r["start"], r["end"], r["pid"], r["host"], r["tasks"], r["todo"], r["interrupted"])
                   for i, r in enumerate(runs)),
        executions=tuple(executions), failed_events=tuple(attempts_failed),
        tasks=tuple(TaskState(t.id, t.kind, t.frame, t.state, t.attempts, t.intermediate, t.planned, t.outputs,
                              t.worker, t.error) for t in tasks.values()),
        graph=planned is not None, warnings=tuple(warnings),
    )


def _read_graph(root: str, warnings: list[str]) -> tuple[list[_Task] | None, str]:
    path = os.path.join(root, STATE_DIR, GRAPH_NAME)
    if not os.path.exists(path):
        return None, ""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
        items = data["tasks"] if isinstance(data, dict) else data
        out = []
        for t in items:
            frame = t.get("frame")
            out.append(_Task(str(t["id"]), str(t.get("kind") or _guess(t["id"])[0]),
                             int(frame) if frame is not None else None, bool(t.get("intermediate", False)),
                             tuple(t.get("outputs") or ())))
        return out, str(data.get("name") or "") if isinstance(data, dict) else ""
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        warnings.append(f"{path}: unreadable planned graph ({exc}); counting from the journal alone")
        return None, ""


_FRAME = re.compile(r"^\d+$")


def _guess(tid: str) -> tuple[str, int | None]:
    # Without graph.json: the planner's ids are '<kind>[.<frame>][.<view>]'.
    parts = tid.split(".")
    frame = next((int(p) for p in parts[1:] if _FRAME.match(p)), None)
    return parts[0], frame


def _mark_assembled_views(tasks: dict[str, _Task]) -> None:
    # Without graph.json: a frame that has an assembly task has intermediate views.
    assembled = {t.frame for t in tasks.values() if t.kind == "assemble"}
    for t in tasks.values():
        if t.kind == "render" and t.frame in assembled:
            t.intermediate = True


def _frames(tasks) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
    final: dict[int, list[str]] = {}
    bad: set[int] = set()
    for t in tasks:
        if t.frame is None:
            continue
        if t.state in ("failed", "blocked"):
            bad.add(t.frame)
        if not t.intermediate:
            final.setdefault(t.frame, []).append(t.state)
    frames = tuple(sorted(final))
    done = tuple(f for f in frames if all(s == "done" for s in final[f]))
    return frames, done, tuple(sorted(bad))


def _driver(run: dict | None) -> tuple[str, bool | None]:
    if run is None:
        return "not started", None
    if run["end"] is not None:
        return ("interrupted" if run["interrupted"] else "finished"), False
    host = run.get("host")
    if host and host != socket.gethostname():
        return "unknown", None
    alive = _pid_alive(run.get("pid"), run.get("start"))
    return ("running" if alive else "stopped"), alive


def _pid_alive(pid, started) -> bool:
    """Whether ``pid`` is a live process that could have written a run event at ``started``."""
    import psutil

    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        proc = psutil.Process(pid)
        if proc.status() == psutil.STATUS_ZOMBIE:
            return False
        born = proc.create_time()
    except psutil.NoSuchProcess:
        return False
    except psutil.AccessDenied:  # another user's process: it exists
        return True
    # The pid was reused by a process younger than the run it would have started.
    return not (isinstance(started, (int, float)) and born > started + _PID_SLACK_S)


def _max_overlap(executions) -> int:
    """How many tasks ran at once at most: the cluster's effective slots (workers × threads)."""
    points = sorted([(x.start, 1) for x in executions] + [(x.end, -1) for x in executions], key=lambda p: (p[0], p[1]))
    best = cur = 0
    for _, step in points:
        cur += step
        best = max(best, cur)
    return max(1, best)


def _eta(tasks, executions, slots: int, unseen: int) -> float:
    """Seconds left: each remaining task at the mean duration of its kind, shared over the slots."""
    by_kind: dict[str, list[float]] = {}
    for x in executions:
        by_kind.setdefault(x.kind, []).append(x.seconds)
    overall = sum(map(sum, by_kind.values())) / sum(map(len, by_kind.values()))
    mean = {k: sum(v) / len(v) for k, v in by_kind.items()}
    work = unseen * overall
    for t in tasks:
        if t.state in ("running", "pending"):
            work += mean.get(t.kind, overall)
    return work / slots


def _logs(root: str, t: _Task) -> tuple[str | None, str | None]:
    # The job's own logs/ first: the journaled path is absolute and goes stale when OUTPUT moves.
    candidates = [os.path.join(root, "logs", f"{t.id}.log"), t.log]
    log = next((p for p in candidates if p and os.path.isfile(p)), None)
    render = os.path.join(root, "logs", f"{t.id}.render.log")
    return log, render if os.path.isfile(render) else None


def _last_time(events) -> float:
    return max((e.get("time", 0.0) for e in events if isinstance(e.get("time"), (int, float))), default=0.0)


def _natural(text: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", text)]


_KINDS = ("terrain", "render", "assemble")


def _kind_order(kind: str):
    return (_KINDS.index(kind) if kind in _KINDS else len(_KINDS), kind)


# -- text ------------------------------------------------------------------------------------------
def format_status(st: JobStatus) -> str:
    """The human summary ``farm status`` prints.

    Example
    -------
    >>> print(format_status(job_status("renders/flight")))   # doctest: +SKIP
    job flight  /renders/flight
    driver  finished (pid 4242) ...
    """
    lines = [f"job {st.name}  {st.root}"]
    driver = st.driver
    if st.pid is not None:
        driver += f" (pid {st.pid}{', alive' if st.alive else ''})"
    if st.started is not None:
        driver += f", started {_clock(st.started)}"
    if st.ended is not None:
        driver += f", ended {_clock(st.ended)}"
    if len(st.runs) > 1:
        driver += f", run {len(st.runs)}"
    lines.append(f"driver   {driver}")
    c = st.counts
    lines.append(f"tasks    {c['done']}/{st.total} done, {c['failed']} failed, {c['running']} running, "
                 f"{c['pending']} pending, {c['blocked']} blocked")
    width = max((len(k) for k in st.by_kind), default=0)
    for kind, n in st.by_kind.items():
        parts = [f"{n[s]} {s}" for s in STATES if n[s]]
        lines.append(f"  {kind:<{width}}  {sum(n.values())}: {', '.join(parts)}")
    if st.frames:
        frames = f"frames   {len(st.frames_done)}/{len(st.frames)} done"
        if st.frames_done:
            frames += f": {st.frames_range}"
        if st.frames_failed:
            frames += f"; failed or blocked: {format_frames(st.frames_failed)}"
        lines.append(frames)
    timing = []
    if st.elapsed is not None:
        timing.append(f"elapsed {_duration(st.elapsed)}")
    if st.mean_task_seconds is not None:
        timing.append(f"mean task {_duration(st.mean_task_seconds)} on {st.slots} slot{'s' * (st.slots > 1)}")
    if st.eta is not None:
        timing.append(f"ETA {_duration(st.eta)}")
    if timing:
        lines.append("time     " + ", ".join(timing))
    if st.failed_attempts > len(st.failures):
        lines.append(f"retries  {st.failed_attempts} failed attempts in all")
    failing = {w: n for w, n in st.by_worker.items() if n["failed"]}
    if failing:  # a worker that fails many tasks is the likely culprit, not the tasks
        lines.append("workers  " + ", ".join(f"{w}: {n['done']} done, {n['failed']} failed attempts"
                                             for w, n in sorted(failing.items(), key=lambda wn: -wn[1]["failed"])))
    for f in st.failures:
        error = _first_line(f.error)
        error = error[len(f.task) + 2:] if error.startswith(f"{f.task}: ") else error  # the id is already there
        lines.append(f"failed   {f.task} (attempt {f.attempts}): {error}")
        if f.log:
            lines.append(f"         log: {f.log}")
        if f.render_log:
            lines.append(f"         renderer log: {f.render_log}")
    for w in st.warnings:
        lines.append(f"warning  {w}")
    return "\n".join(lines)


def _first_line(text: str) -> str:
    return (text.strip().splitlines() or [""])[0]


def _clock(t: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t))


def _duration(s: float) -> str:
    if s < 60:
        return f"{s:.1f} s"
    m, sec = divmod(int(round(s)), 60)
    if m < 60:
        return f"{m} min {sec:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"
