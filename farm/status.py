"""Where a job stands, from its journal (and planned graph) alone: safe to read while it runs.

``job_status(OUTPUT)`` folds the job's journal (``farm.state.fold``, the one
reader of journals) as another process appends to it and, when the driver
wrote it, reads the planned graph (``graph.jsonl``: the total, kinds, frames,
and which tasks have not started). It never writes anything, never talks to
dask, and needs no spec. The job's state directory is found with
``farm.layout.namespaces``: the only job in OUTPUT, or the one ``job`` names.

States are those of the latest run (see ``farm.state``). A task submitted and
not finished is running while the driving process lives, pending once it is
gone. A journal without a graph file (written by an older farm) still gives
the counts, failures, runs and workers; kinds and frames need the graph.

Example
-------
>>> st = job_status("renders/flight")                   # doctest: +SKIP
>>> st.counts["done"], st.frames_range, st.driver       # doctest: +SKIP
(48, '0-47', 'finished')
"""
from __future__ import annotations

import difflib
import os
import re
import socket
import time
from dataclasses import asdict, dataclass, field, replace

from jobs.frames import format_frames
from jobs.graph import GraphFileError, TaskGraph, read_graph

from .errors import FarmError
from .journal import Journal
from .layout import GRAPH_NAME, JOURNAL_NAME, STATE_DIR, namespaces, state_dir
from .state import JobState, StoryLine, fold
from .verify import FileRecord

__all__ = ["job_status", "format_status", "JobStatus", "TaskState", "Execution", "FailedAttempt", "Failure", "RunInfo",
           "NoJobError", "AmbiguousJobError", "UnknownTaskError", "GRAPH_NAME", "STATES", "find_job", "load_job",
           "task_story", "format_story", "LoadedJob"]

STATES = ("done", "failed", "running", "pending", "blocked")
# How the fold's states show: handed out is running; lost (requeued) and invalid (to be redone) are pending.
_SHOWN = {"done": "done", "failed": "failed", "running": "running", "queued": "running", "pending": "pending",
          "lost": "pending", "invalid": "pending", "blocked": "blocked"}
# Process start times are rounded; a driver started this long after its own run event cannot be it.
_PID_SLACK_S = 2.0
UNKNOWN_KIND = "task"  # the kind shown for tasks of a journal without its graph file


class NoJobError(FarmError):
    """The directory holds neither a journal nor a planned graph (of the job asked for): no job has run there."""

    retryable = False

    def __init__(self, root: str, job: str | None = None, known: tuple[str, ...] = ()):
        if job is None:
            text = f"{root}: no farm journal ({STATE_DIR}/<job>/{JOURNAL_NAME}) here; is it a job's output directory?"
        else:
            text = (f"{root}: no job {job!r} here (no farm journal {STATE_DIR}/{job}/{JOURNAL_NAME}); "
                    + (f"jobs here: {', '.join(_label(n) for n in known)}" if known else "no jobs here"))
        super().__init__(text)
        self.root, self.job, self.known = root, job, tuple(known)

    def __reduce__(self):
        return (type(self), (self.root, self.job, self.known))


class AmbiguousJobError(FarmError):
    """The directory holds several jobs (namespaces) and none was named."""

    retryable = False

    def __init__(self, root: str, known: tuple[str, ...]):
        super().__init__(f"{root}: holds {len(known)} jobs ({', '.join(_label(n) for n in known)}); "
                         "name one with --job NAME")
        self.root, self.known = root, tuple(known)

    def __reduce__(self):
        return (type(self), (self.root, self.known))


class UnknownTaskError(FarmError):
    """A task id the job does not have (``close`` lists the nearest ones)."""

    retryable = False

    def __init__(self, job: str, task: str, close: tuple[str, ...] = ()):
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        super().__init__(f"{job}: no task {task!r} in this job{hint}")
        self.job, self.task, self.close = job, task, tuple(close)

    def __reduce__(self):
        return (type(self), (self.job, self.task, self.close))


def _label(namespace: str) -> str:
    return namespace or f"(the legacy {STATE_DIR}/{JOURNAL_NAME})"


@dataclass(frozen=True, slots=True)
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


@dataclass(frozen=True, slots=True)
class Execution:
    """One finished execution of a task (``Done`` or ``Adopted``): who ran it, from when to when."""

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


@dataclass(frozen=True, slots=True)
class FailedAttempt:
    """One ``Failed`` event: an attempt that raised (``final``: no retry followed in its run)."""

    task: str
    kind: str
    worker: str | None
    time: float
    run: int
    error: str
    final: bool


@dataclass(frozen=True, slots=True)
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


@dataclass(frozen=True, slots=True)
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
    and a task has finished. ``namespace`` is the job's folder in ``.farm``
    (``""``: a journal from before namespaces).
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
    namespace: str = ""
    lost_attempts: int = 0
    adopted: int = 0

    @property
    def frames_range(self) -> str:
        return format_frames(self.frames_done)

    @property
    def finished(self) -> bool:
        """True when every task is done."""
        return self.total > 0 and self.counts.get("done", 0) == self.total

    def to_dict(self, tasks: bool = False) -> dict:
        """Plain JSON values (``--json``); per-task states and executions only when ``tasks``."""
        out = asdict(self if tasks else replace(self, tasks=(), executions=(), failed_events=()))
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


# -- finding and folding a job -------------------------------------------------------------------------
def find_job(root: str, job: str | None = None) -> str:
    """The namespace of the job in ``root``: the one ``job`` names, or the only one there.

    Raises ``NoJobError`` (none, or not the one named) or ``AmbiguousJobError`` (several, none named).
    """
    known = tuple(namespaces(root))
    if job is not None:
        if job in known:
            return job
        raise NoJobError(root, job, known)
    if not known:
        raise NoJobError(root)
    if len(known) > 1:
        raise AmbiguousJobError(root, known)
    return known[0]


@dataclass(frozen=True)
class LoadedJob:
    """A job's folded journal and planned graph (None without a readable graph file), as every reader sees it."""

    root: str
    namespace: str
    state_dir: str
    state: JobState
    graph: TaskGraph | None
    warnings: tuple[str, ...] = ()


def load_job(root: str, job: str | None = None) -> LoadedJob:
    """Find the job in ``root`` (see ``find_job``), read its graph file and fold its journal."""
    root = os.path.abspath(root)
    ns = find_job(root, job)
    sd = state_dir(root, ns)
    warnings: list[str] = []
    graph = None
    path = os.path.join(sd, GRAPH_NAME)
    if os.path.exists(path):
        try:
            graph = read_graph(path)
        except GraphFileError as exc:
            warnings.append(f"unreadable planned graph ({exc}); counting from the journal alone")
    journal = Journal(sd)
    state = fold(journal.events(), graph)
    if journal.skipped:
        warnings.append(f"{len(journal.skipped)} journal line(s) cut short by a crash were skipped "
                        f"(line {', '.join(map(str, journal.skipped[:5]))})")
    if state.stale:
        warnings.append(f"{len(state.stale)} journaled tasks are not in the planned graph (an older spec)")
    if state.anomaly_count:
        warnings.append(f"{state.anomaly_count} move(s) the task state table forbids, e.g. {state.anomalies[0]}"
                        " (finished work redone by an older farm?)")
    return LoadedJob(root, ns, sd, state, graph, tuple(warnings))


def job_status(root: str, now: float | None = None, job: str | None = None) -> JobStatus:
    """The state of the job in output directory ``root``, from its journal and planned graph.

    Example
    -------
    >>> st = job_status("renders/flight")            # doctest: +SKIP
    >>> print(format_status(st))                     # doctest: +SKIP
    """
    now = time.time() if now is None else float(now)
    return status_of(load_job(root, job), now)


def status_of(loaded: LoadedJob, now: float) -> JobStatus:
    """``job_status`` of an already loaded job."""
    root, state, graph = loaded.root, loaded.state, loaded.graph
    planned = graph.by_id() if graph is not None else {}
    runs = state.runs
    last = runs[-1] if runs else None
    driver, alive = _driver(last)

    kinds = {tid: (t.kind, t.frame) for tid, t in planned.items()}
    unknown = (UNKNOWN_KIND, None)

    def kind_frame(tid: str) -> tuple[str, int | None]:
        return kinds.get(tid, unknown)

    tasks: list[TaskState] = []
    for tid, info in state.tasks.items():
        shown = _SHOWN[info.state]
        if shown == "running" and alive is False:
            shown = "pending"  # its driver is gone: nobody will finish it
        t = planned.get(tid)
        kind, frame = kind_frame(tid)
        last_done = info.last_done
        tasks.append(TaskState(tid, kind, frame, shown, info.attempts, bool(t and t.intermediate),
                               tuple(t.outputs) if t else (), tuple(last_done.outputs) if shown == "done" and last_done
                               else (), info.worker, None if shown == "done" else info.error))

    total = len(tasks)
    if graph is None and last is not None:
        total = max(total, last.started.tasks)  # tasks never journaled are pending
    counts = {s: 0 for s in STATES}
    by_kind: dict[str, dict[str, int]] = {}
    for t in tasks:
        counts[t.state] += 1
        k = by_kind.setdefault(t.kind, {s: 0 for s in STATES})
        k[t.state] += 1
    counts["pending"] += total - len(tasks)

    executions = tuple(Execution(x.task, *kind_frame(x.task), x.worker, float(x.start), float(x.end), max(0, x.run))
                       for x in state.executions if x.start is not None and x.end is not None)
    failed_events = tuple(FailedAttempt(f.task, kind_frame(f.task)[0], f.worker, f.time, max(0, f.run), f.error, f.final)
                          for f in state.failures)
    frames, frames_done, frames_failed = _frames(tasks)
    started = last.started.time if last else None
    ended = last.ended.time if last and last.ended else None
    if started is None:
        elapsed = None
    elif ended is not None:
        elapsed = ended - started
    else:
        elapsed = (now if alive is not False else max(state.last_time or started, started)) - started
    current = [x for x in executions if x.run == len(runs) - 1] or list(executions)
    slots = _max_overlap(current)
    mean = sum(x.seconds for x in current) / len(current) if current else None
    eta = None
    if driver in ("running", "unknown") and current:
        eta = _eta(tasks, current, slots, total - len(tasks))
    info = state.tasks
    failures = tuple(
        Failure(t.id, t.kind, t.frame, t.attempts, t.error or "failed", *_logs(root, t.id, info[t.id].log),
                info[t.id].failed_at)
        for t in sorted(tasks, key=lambda t: (t.frame is None, t.frame or 0, t.id)) if t.state == "failed"
    )
    workers = tuple(sorted({x.worker for x in executions if x.worker} | {f.worker for f in failed_events if f.worker},
                           key=_natural))
    latest = max(0, len(runs) - 1)
    by_worker = {w: {"done": 0, "failed": 0} for w in workers}
    for items, key in ((executions, "done"), (failed_events, "failed")):  # one pass: a job has many workers
        for x in items:
            if x.worker and x.run == latest:
                by_worker[x.worker][key] += 1
    name = state.name or (graph.name if graph is not None else "") or loaded.namespace or os.path.basename(root)
    return JobStatus(
        root=root, name=name, now=now, driver=driver,
        pid=last.started.pid if last else None, alive=alive, started=started, ended=ended, elapsed=elapsed, eta=eta,
        mean_task_seconds=mean, slots=slots, total=total, counts=counts,
        by_kind={k: by_kind[k] for k in sorted(by_kind, key=_kind_order)}, frames=frames, frames_done=frames_done,
        frames_failed=frames_failed, failures=failures, failed_attempts=len(failed_events), workers=workers,
        by_worker={w: n for w, n in by_worker.items() if n["done"] or n["failed"]},
        runs=tuple(RunInfo(r.index, r.started.time, r.ended.time if r.ended else None, r.started.pid, r.started.host,
                           r.started.tasks, r.started.todo, r.ended.interrupted if r.ended else None) for r in runs),
        executions=executions, failed_events=failed_events, tasks=tuple(tasks),
        graph=graph is not None, warnings=loaded.warnings, namespace=loaded.namespace,
        lost_attempts=len(state.lost), adopted=sum(x.adopted for x in state.executions),
    )


# -- a task's story ----------------------------------------------------------------------------------
def task_story(root: str, task: str, job: str | None = None) -> tuple[LoadedJob, tuple[StoryLine, ...]]:
    """The job and the story of ``task`` in it (every event and transition, with times, workers, errors)."""
    loaded = load_job(root, job)
    try:
        return loaded, loaded.state.story(task)
    except KeyError:
        known = list(loaded.state.tasks) + sorted(loaded.state.stale)
        close = tuple(difflib.get_close_matches(task, known, n=3, cutoff=0.6))
        raise UnknownTaskError(loaded.namespace or loaded.root, task, close) from None


def format_story(loaded: LoadedJob, task: str, story: tuple[StoryLine, ...]) -> str:
    """The text ``farm status OUTPUT --task ID`` prints."""
    info = loaded.state.tasks.get(task)
    t = loaded.graph.by_id().get(task) if loaded.graph is not None else None
    head = f"task {task}"
    if t is not None:
        head += f" ({t.kind}" + (f", frame {t.frame}" if t.frame is not None else "") + ")"
    if info is not None:
        head += f"  {info.state}, {info.attempts} attempt{'s' * (info.attempts != 1)}, " \
                f"{info.executions} completion{'s' * (info.executions != 1)}"
    else:
        head += "  not in the planned graph (an older spec)"
    lines = [head]
    for s in story:
        move = f"{s.transition[0]} → {s.transition[1]}" if s.transition else ""
        parts = [f"{_clock(s.time)}", f"run {s.run + 1}" if s.run >= 0 else "     ", f"{s.event:<8}", f"{move:<20}"]
        extra = []
        if s.attempt:
            extra.append(f"attempt {s.attempt}")
        if s.worker:
            extra.append(f"on {s.worker}")
        if s.detail:
            extra.append(s.detail)
        lines.append("  ".join(parts) + "  " + ", ".join(extra))
    return "\n".join(line.rstrip() for line in lines)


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


def _driver(run) -> tuple[str, bool | None]:
    if run is None:
        return "not started", None
    if run.ended is not None:
        return ("interrupted" if run.ended.interrupted else "finished"), False
    host = run.started.host
    if host and host != socket.gethostname():
        return "unknown", None
    alive = _pid_alive(run.started.pid, run.started.time)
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


def _logs(root: str, tid: str, journaled: str | None) -> tuple[str | None, str | None]:
    # The job's own logs/ first: the journaled path is absolute and goes stale when OUTPUT moves.
    candidates = [os.path.join(root, "logs", f"{tid}.log"), journaled]
    log = next((p for p in candidates if p and os.path.isfile(p)), None)
    render = os.path.join(root, "logs", f"{tid}.render.log")
    return log, render if os.path.isfile(render) else None


def _natural(text: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", text)]


_KINDS = ("terrain", "render", "assemble", "qc", "encode", "deliver")  # the order a job makes them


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
    lines = [f"job {st.name}  {st.root}" + (f"  ({STATE_DIR}/{st.namespace})" if st.namespace else "")]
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
    if st.lost_attempts:
        lines.append(f"lost     {st.lost_attempts} attempts lost with their workers (requeued)")
    if st.adopted:
        lines.append(f"adopted  {st.adopted} completions recorded by workers and adopted on resume")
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
