"""Running a task graph on dask: the only place that submits work and writes the journal.

Results travel as paths and small records. A task is submitted only when its
dependencies are done and journaled, and its future is released as soon as it
finishes, so dask never holds (or recomputes) finished results: the files on
disk and the journal are the truth. A second run of the same graph does only
what is missing or broken.
"""
from __future__ import annotations

import hashlib
import os
import signal
import socket
import time
import uuid
from dataclasses import dataclass, field

from jobs.frames import preview_order
from jobs.graph import Task, TaskGraph
from jobs.spec import ClusterSection

from .cluster import open_client
from .errors import ClusterError
from .journal import STATE_DIR, Journal, TaskRecord
from .verify import check_output
from .schedule import Schedule
from .tasks.paths import output_path

__all__ = ["execute", "RunResult", "resume_state", "task_fingerprints"]


@dataclass(frozen=True)
class RunResult:
    """How a run ended. ``ok`` is True when every task of the graph is done."""

    total: int
    skipped: int
    done: tuple[str, ...] = ()
    failed: tuple[str, ...] = ()
    blocked: tuple[str, ...] = ()
    interrupted: bool = False
    seconds: float = 0.0
    errors: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not (self.failed or self.blocked or self.interrupted)


def task_fingerprints(graph: TaskGraph) -> dict[str, str]:
    """For each task, a hash that changes when what it would produce changes.

    It covers the task's kind, parameters and paths, the size and time of the
    files from outside the job it reads (a .ter edited in place), and the
    fingerprints of the tasks it depends on — so a new terrain seed also
    re-renders every frame made from the old terrain.
    """
    out: dict[str, str] = {}
    for t in graph.tasks:
        files = []
        for path in t.inputs:
            if os.path.isabs(path):
                try:
                    st = os.stat(path)
                    files.append((path, st.st_size, st.st_mtime_ns))
                except OSError:
                    files.append((path, None, None))
        text = repr((t.kind, sorted(t.params.items()), t.inputs, t.outputs, t.expect, files, [out[d] for d in t.deps]))
        out[t.id] = hashlib.sha1(text.encode()).hexdigest()[:16]
    return out


def resume_state(graph: TaskGraph, records: dict[str, TaskRecord], root: str, *, allow_constant: bool = False,
                 journal: Journal | None = None) -> set[str]:
    """Ids of tasks that need not run: journaled done, same fingerprint, outputs present and verified.

    Each output must have the journaled size and still pass the checks it
    passed when written (decodes, expected size, not constant). An
    intermediate output (a cube face) may be gone once everything that needs
    it is done; it is redone only when something downstream is not.
    """
    dependents = graph.dependents()
    fingerprints = task_fingerprints(graph)
    done: set[str] = set()
    for task in reversed(graph.tasks):
        r = records.get(task.id)
        if r is None or r.state != "done" or r.meta.get("fingerprint") != fingerprints[task.id]:
            continue
        reason = _output_problem(task, r, root, allow_constant)
        if reason is None or (task.intermediate and dependents[task.id] and all(d in done for d in dependents[task.id])):
            done.add(task.id)
        elif journal is not None and reason != "missing intermediate":
            journal.append("invalid", task=task.id, reason=reason)
    return done


def _output_problem(task: Task, record: TaskRecord, root: str, allow_constant: bool) -> str | None:
    sizes = {o.path: o.size for o in record.outputs}
    for rel in task.outputs:
        full = output_path(root, rel)
        if not os.path.exists(full):
            return "missing intermediate" if task.intermediate else f"{rel}: missing"
        if os.path.getsize(full) != sizes.get(rel):
            return f"{rel}: size {os.path.getsize(full)} differs from the journal's {sizes.get(rel)}"
        if not task.intermediate:
            reason = check_output(full, task.expect, allow_constant=allow_constant or task.kind == "terrain")
            if reason:
                return f"{rel}: {reason}"
    return None


def _write_graph(graph: TaskGraph, root: str) -> None:
    path = os.path.join(root, STATE_DIR, "graph.json")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + f".tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(graph.to_json(indent=None))
    os.replace(tmp, path)


def _check_shared_output(client, root: str, cluster: ClusterSection | None, scheduler: str | None) -> None:
    """With workers on other machines, every worker must see the output directory (checked, not assumed)."""
    remote = scheduler or (cluster is not None and (cluster.address or cluster.jobqueue))
    if not remote:
        return
    probe = os.path.join(root, STATE_DIR, f"probe-{uuid.uuid4().hex[:8]}")
    with open(probe, "w") as fh:
        fh.write("tgs-farm")
    try:
        seen = client.run(os.path.exists, probe)
    finally:
        os.unlink(probe)
    blind = sorted(w for w, ok in seen.items() if not ok)
    if blind:
        raise ClusterError(f"the output directory {root} is not visible on worker(s) {', '.join(blind)}: "
                           "put it on storage every worker mounts at the same path")


class _Stop(Exception):
    pass


def execute(graph: TaskGraph, root: str, cluster: ClusterSection | None = None, *, scheduler: str | None = None,
            workers: int | None = None, threads: int | None = None, retries: int = 2, allow_constant: bool = False,
            preview_every: int = 0, timeout: float | None = None, progress: bool = True, client=None) -> RunResult:
    """Run every task of ``graph`` that is not already done in ``root``; see the module docstring.

    Example
    -------
    >>> result = execute(plan(spec), spec.output)      # doctest: +SKIP
    >>> result.ok                                      # doctest: +SKIP
    True
    """
    t0 = time.time()
    root = os.path.abspath(root)
    os.makedirs(root, exist_ok=True)
    journal = Journal(root)
    already = resume_state(graph, journal.replay(), root, allow_constant=allow_constant, journal=journal)
    _write_graph(graph, root)
    order = _order(graph, preview_every)
    sched = Schedule(graph, done=set(already), retries=retries, order=order)
    if sched.is_finished():
        return RunResult(len(graph), len(already), seconds=time.time() - t0)

    journal.append("run", graph=graph.name, tasks=len(graph), todo=sched.todo, pid=os.getpid(), host=socket.gethostname())
    done, errors = [], {}
    interrupted = False
    previous = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise _Stop()

    try:
        signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        previous = None
    bar = _Progress(len(graph) - len(already), enabled=progress)
    try:
        if client is not None:
            interrupted = _drive(client, graph, root, sched, journal, allow_constant, timeout, done, errors, bar)
        else:
            if not (scheduler or (cluster is not None and (cluster.address or cluster.jobqueue))):
                _prepare_renderers(sched)
            with open_client(cluster, scheduler=scheduler, workers=workers, threads=threads) as c:
                bar.dashboard(c)
                _check_shared_output(c, root, cluster, scheduler)
                interrupted = _drive(c, graph, root, sched, journal, allow_constant, timeout, done, errors, bar)
    except (KeyboardInterrupt, _Stop):
        interrupted = True
    finally:
        bar.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        journal.append("end", interrupted=interrupted, done=len(done), failed=len(sched.failed))
        journal.close()
    return RunResult(len(graph), len(already), tuple(done), tuple(sorted(sched.failed)), tuple(sorted(sched.blocked)),
                     interrupted, time.time() - t0, errors)


def _prepare_renderers(sched: Schedule) -> None:
    """Let each renderer class the remaining tasks use get ready once (e.g. fill numba's cache),
    so local workers load compiled code instead of each compiling it side by side."""
    kinds = {type(t.params["renderer"]) for tid, t in sched.tasks.items()
             if t.kind == "render" and tid not in sched.done and "renderer" in t.params}
    for cls in kinds:
        prepare = getattr(cls, "prepare", None)
        if callable(prepare):
            prepare()


def _order(graph: TaskGraph, every: int) -> dict[str, int]:
    frames = sorted({t.frame for t in graph if t.frame is not None})
    rank = {f: i for i, f in enumerate(preview_order(frames, every))}
    return {t.id: (rank.get(t.frame, -1) + 1) * len(graph) + i for i, t in enumerate(graph)}


def _drive(client, graph, root, sched: Schedule, journal: Journal, allow_constant, timeout, done, errors, bar) -> bool:
    from distributed import as_completed
    from distributed.client import FutureCancelledError

    from .worker import run_task

    token = uuid.uuid4().hex[:8]
    fingerprints = task_fingerprints(graph)
    live: dict = {}  # future → task id
    pending = as_completed()
    failures_by_worker: dict[str, set[str]] = {}
    avoid: set[str] = set()

    def submit_ready() -> None:
        ready = sched.pop_ready()
        if ready:
            allowed = _allowed_workers(client, avoid)
            where = {"workers": allowed, "allow_other_workers": False} if allowed else {}
            # One client.map per priority: a batch costs one message, not one per task.
            for priority in sorted({t.priority for t in ready}, reverse=True):
                batch = [t for t in ready if t.priority == priority]
                for t in batch:
                    journal.append("submit", task=t.id, attempt=sched.attempts[t.id])
                keys = [f"{t.id}#{sched.attempts[t.id]}-{token}" for t in batch]
                futures = client.map(run_task, batch, root=root, allow_constant=allow_constant, timeout=timeout,
                                     key=keys, pure=False, priority=priority, **where)
                for t, fut in zip(batch, futures):
                    live[fut] = t.id
                pending.update(futures)
        bar.update(len(done), len(sched.failed), len(sched.running))

    try:
        submit_ready()
        while live:
            # Everything that has finished by now, at least one: O(1) per completion, however many are live.
            finished = pending.next_batch(block=True)
            finished = list(finished)
            ok = [f for f in finished if f.status == "finished"]
            # One round trip for every result of this batch, not one per task.
            results = dict(zip(ok, client.gather(ok))) if ok else {}
            for fut in finished:
                tid = live.pop(fut)
                task = sched.tasks[tid]
                if fut in results:
                    rec = results[fut]
                    rec["meta"] = {**rec.get("meta", {}), "fingerprint": fingerprints[tid]}
                    journal.append("done", task=tid, attempt=sched.attempts[tid], **rec)
                    sched.finished(tid)
                    done.append(tid)
                else:
                    try:
                        exc = fut.exception()
                    except FutureCancelledError as cancelled:
                        exc = cancelled
                    message = _failure_message(exc, root, tid)
                    worker = getattr(exc, "worker", None)
                    if worker and getattr(exc, "retryable", True):  # bad input says nothing about the worker
                        failures_by_worker.setdefault(worker, set()).add(tid)
                        if len(failures_by_worker[worker]) >= BAD_WORKER_FAILURES:
                            avoid.add(worker)
                    outcome = sched.failed_attempt(tid, bool(getattr(exc, "retryable", True)))
                    journal.append("failed", task=tid, attempt=sched.attempts[tid], error=message, worker=worker,
                                   log=getattr(exc, "log", None) or _log_if_exists(root, tid),
                                   final=outcome.action == "failed")
                    if outcome.action == "failed":
                        errors[tid] = message
                        for b in outcome.blocked:
                            journal.append("blocked", task=b, by=tid)
                fut.release()
            submit_ready()
        return False
    except (KeyboardInterrupt, _Stop):
        try:
            client.cancel(list(live), force=True)
        except Exception:  # the cluster may already be going away; nothing more to cancel then
            pass
        return True


#: A worker on which this many different tasks failed gets no more tasks of this job.
BAD_WORKER_FAILURES = 3


def _allowed_workers(client, avoid: set[str]) -> list[str] | None:
    if not avoid:
        return None
    alive = [w for w in client.scheduler_info(n_workers=-1)["workers"] if w not in avoid]
    return alive or None


def _log_if_exists(root: str, tid: str) -> str | None:
    path = os.path.join(root, "logs", f"{tid}.log")
    return path if os.path.exists(path) else None


def _failure_message(exc: BaseException, root: str, tid: str) -> str:
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        log = _log_if_exists(root, tid)
        if log and "timed out after" in open(log, encoding="utf-8").read():
            return "timed out (the worker running it was stopped)"
        return "the worker running it died"
    from .worker import TaskFailed

    if isinstance(exc, TaskFailed):
        return exc.message  # without the task id the driver prints beside it anyway
    return str(exc) or type(exc).__name__


class _Progress:
    """A rich progress bar with done / failed / running counts and an ETA (quiet when disabled)."""

    def __init__(self, total: int, enabled: bool = True):
        self.enabled = enabled
        self.total = total
        self._p = None
        if enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self._p = Progress(TextColumn("[bold]farm"), BarColumn(), MofNCompleteColumn(),
                               TextColumn("{task.fields[status]}"), TimeElapsedColumn(), TextColumn("ETA"),
                               TimeRemainingColumn(), transient=False)
            self._p.start()
            self._id = self._p.add_task("run", total=total, status="")

    def dashboard(self, client) -> None:
        link = getattr(client, "dashboard_link", None)
        if self._p is not None and link and "None" not in str(link):
            self._p.console.print(f"dask dashboard: {link}")

    def update(self, done: int, failed: int, running: int) -> None:
        if self._p is not None:
            self._p.update(self._id, completed=done + failed,
                           status=f"done {done}  failed {failed}  running {running}")

    def close(self) -> None:
        if self._p is not None:
            self._p.stop()
