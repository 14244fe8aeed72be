"""Running a task graph on dask: the only place that submits work and writes the journal.

The worker records completion itself (``farm.commits``): a task's outputs are
verified and in place before its commit record is fsynced, so whatever
happens to the driver, a finished task is known to be finished. The driver

- takes the job's lock, removes dead writers' temporary files, adopts commit
  records the journal missed (after verifying their outputs), and only then
  works out what is left to run;
- keeps a bounded window of submitted tasks (about two per worker thread,
  more for very short tasks), highest priority first, so a dead worker loses
  only what it was running and two jobs on one scheduler share it;
- reads results from the commit files, never over dask, and releases each
  future as soon as it is finished, so dask never holds or recomputes results;
- counts attempts by its own policy: a task lost with its worker counts only
  if it had started, a deterministic error is never retried;
- on SIGINT/SIGTERM drains: stops submitting, gives running tasks a few
  seconds, journals what finished, and returns ``interrupted``. The signal
  only sets a flag, so it never cuts a batch short in the middle of journaling.
"""
from __future__ import annotations

import os
import queue
import signal
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Callable, Mapping

from jobs.frames import preview_order
from jobs.graph import Task, TaskGraph, fingerprints, write_graph
from jobs.spec import ClusterSection

from .cluster import open_client
from .commits import CommitTail, Started, read_commits, remove_dead_writers
from .errors import ClusterError
from .events import Adopted, Blocked, Done, Failed, Invalid, Lost, RunEnded, RunStarted, Submitted
from .journal import Journal
from .layout import GRAPH_NAME, JOURNAL_NAME, STATE_DIR, state_dir
from .lock import JobLock
from .schedule import BAD_WORKER_FAILURES, Schedule
from .state import fold
from .tasks.paths import output_path
from .verify import check_output, file_record

__all__ = ["execute", "RunResult", "resume_state", "task_fingerprints", "DRAIN_SECONDS"]

#: How long an interrupted run waits for the tasks already running before it stops.
DRAIN_SECONDS = 6.0
#: How long a run waits with no worker at all before it gives up (a local cluster) or says so.
NO_WORKERS_SECONDS = 30.0
#: Environment hook for tests: ``stage:seconds`` makes the driver sleep once at that stage
#: ("batch": a batch of finished tasks is in hand, "journal": half of it is journaled).
PAUSE_ENV = "TGS_FARM_TEST_PAUSE"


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
    adopted: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not (self.failed or self.blocked or self.interrupted)


def task_fingerprints(graph: TaskGraph) -> dict[str, str]:
    """``jobs.graph.fingerprints`` (computed once per graph object)."""
    return fingerprints(graph)


# -- resume -------------------------------------------------------------------------------------
def resume_state(graph: TaskGraph, records: Mapping, root: str, *, allow_constant: bool = False,
                 journal: Journal | None = None, check: Callable[[], None] | None = None) -> set[str]:
    """Ids of tasks that need not run: journaled done, same fingerprint, outputs present and verified.

    ``records`` maps task ids to their last completion (``farm.events.Done``
    or ``Adopted``; the transitional ``TaskRecord`` is read too). Each output
    must have the journaled size and still pass the checks it passed when
    written (decodes, expected size, not constant): decoded again only when
    modified since (``farm verify`` decodes and checksums everything). An intermediate output (a
    cube face) may be gone once everything that needs it is done; it is redone
    only when something downstream is not. ``check`` is called now and then
    (it may raise to stop: an interrupt while thousands of outputs are checked).
    """
    dependents = graph.dependents()
    fps = fingerprints(graph)
    done: set[str] = set()
    for n, task in enumerate(reversed(graph.tasks)):
        if check is not None and n % 256 == 0:
            check()
        r = records.get(task.id)
        if r is None or getattr(r, "state", "done") != "done":
            continue
        fp = getattr(r, "fingerprint", None) or getattr(r, "meta", {}).get("fingerprint")
        if fp != fps[task.id]:
            continue
        reason = _output_problem(task, r.outputs, root, allow_constant, unchanged_since=getattr(r, "end", None))
        if reason is None or (task.intermediate and dependents[task.id] and all(d in done for d in dependents[task.id])):
            done.add(task.id)
        elif journal is not None and reason != "missing intermediate":
            journal.append(Invalid(time.time(), task.id, reason))
    return done


def _output_problem(task: Task, outputs, root: str, allow_constant: bool, checksum: bool = False,
                    unchanged_since: float | None = None) -> str | None:
    """Why the recorded outputs of ``task`` are not good now (None: they are).

    Each must exist with the recorded size (and checksum, with ``checksum``)
    and pass ``check_output``; a file not modified since ``unchanged_since``
    (the record's end) is the one that passed it then, so a resume of
    thousands of frames stats them instead of decoding each again.
    """
    recorded = {o.path: o for o in outputs}
    for rel in task.outputs:
        full = output_path(root, rel)
        try:
            st = os.stat(full)
        except FileNotFoundError:
            return "missing intermediate" if task.intermediate else f"{rel}: missing"
        want = recorded.get(rel)
        if want is None or st.st_size != want.size:
            return f"{rel}: size {st.st_size} differs from the record's {want.size if want else None}"
        if checksum and file_record(root, rel).sha256 != want.sha256:
            return f"{rel}: checksum differs from the record's"
        if task.intermediate or (unchanged_since is not None and st.st_mtime <= unchanged_since + 1.0):
            continue
        reason = check_output(full, task.expect, allow_constant=allow_constant or task.kind == "terrain")
        if reason:
            return f"{rel}: {reason}"
    return None


def _adopt(graph: TaskGraph, sd: str, journal: Journal, known: Mapping, root: str, allow_constant: bool) -> list[str]:
    """Journal as ``Adopted`` each worker-committed completion the journal lacks, once its outputs verify."""
    tasks = graph.by_id()
    fps = fingerprints(graph)
    latest: dict[str, Done] = {}
    for rec in read_commits(sd):
        if rec.task in tasks and rec.fingerprint == fps[rec.task]:
            best = latest.get(rec.task)
            if best is None or (rec.end or 0) >= (best.end or 0):
                latest[rec.task] = rec
    adopted = []
    for tid, rec in latest.items():
        last = known.get(tid)
        if last is not None and last.fingerprint == rec.fingerprint and tuple(last.outputs) == tuple(rec.outputs):
            continue  # journaled already
        if _output_problem(tasks[tid], rec.outputs, root, allow_constant, checksum=True) is None:
            journal.append(Adopted(time.time(), tid, rec.attempt, rec.worker, rec.start, rec.end, rec.outputs,
                                   rec.fingerprint, rec.meta))
            adopted.append(tid)
    return adopted


def _migrate_legacy(root: str, sd: str, name: str) -> bool:
    """Move a journal written before namespaces (``root/.farm/journal.jsonl``) of this job into its namespace."""
    legacy = os.path.join(root, STATE_DIR, JOURNAL_NAME)
    target = os.path.join(sd, JOURNAL_NAME)
    if not name or os.path.exists(target) or not os.path.exists(legacy):
        return False
    owner = None
    for e in Journal(os.path.join(root, STATE_DIR)).events():
        if isinstance(e, RunStarted):
            owner = e.graph
            break
    if owner != name:
        return False
    os.makedirs(sd, exist_ok=True)
    os.replace(legacy, target)
    old_graph = os.path.join(root, STATE_DIR, "graph.json")
    if os.path.exists(old_graph):
        os.unlink(old_graph)  # the old single-document graph; the namespace gets graph.jsonl
    return True


def _remove_leftovers(root: str) -> list[str]:
    """Delete the temporary files of writers that are gone (a worker killed while writing)."""
    from projections.files import stale_temporaries

    removed = []
    for path in stale_temporaries(root):
        try:
            os.unlink(path)
            removed.append(path)
        except FileNotFoundError:
            pass
    return removed


def _check_shared_output(client, sd: str, cluster: ClusterSection | None, scheduler: str | None) -> None:
    """With workers on other machines, every worker must see the output directory (checked, not assumed)."""
    remote = scheduler or (cluster is not None and (cluster.address or cluster.jobqueue))
    if not remote:
        return
    probe = os.path.join(sd, f"probe-{uuid.uuid4().hex[:8]}")
    with open(probe, "w") as fh:
        fh.write("tgs-farm")
    try:
        seen = client.run(os.path.exists, probe)
    finally:
        os.unlink(probe)
    blind = sorted(w for w, ok in seen.items() if not ok)
    if blind:
        raise ClusterError(f"the output directory {os.path.dirname(os.path.dirname(sd))} is not visible on worker(s) "
                           f"{', '.join(blind)}: put it on storage every worker mounts at the same path")


# -- signals ------------------------------------------------------------------------------------
class _Stopped(Exception):
    """Raised at a safe point once an interrupt was asked for before the run's loop started."""


class _Interrupts:
    """SIGINT/SIGTERM set a flag (never raise), so no batch is cut short; the driver checks it.

    A second signal skips the wait for running tasks; a third raises KeyboardInterrupt (a way out
    should the driver hang).
    """

    def __init__(self) -> None:
        self.count = 0
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return self.count > 0

    @property
    def urgent(self) -> bool:
        return self.count > 1

    def _handle(self, signum, frame) -> None:
        self.count += 1
        self.signum = signum
        if self.count >= 3:
            raise KeyboardInterrupt

    def check(self) -> None:
        if self.count:
            raise _Stopped()

    def __enter__(self) -> "_Interrupts":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.getsignal(sig)
                signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def _pause(stage: str, _done: set = set()) -> None:
    value = os.environ.get(PAUSE_ENV)
    if value and stage not in _done:
        want, _, seconds = value.partition(":")
        if want == stage:
            _done.add(stage)
            sys.stderr.write(f"farm: test pause at {stage}\n")
            sys.stderr.flush()
            time.sleep(float(seconds or 1))


def _say(message: str) -> None:
    sys.stderr.write(f"farm: {message}\n")
    sys.stderr.flush()


# -- the run --------------------------------------------------------------------------------------
def execute(graph: TaskGraph, root: str, cluster: ClusterSection | None = None, *, scheduler: str | None = None,
            workers: int | None = None, threads: int | None = None, retries: int = 2, allow_constant: bool = False,
            preview_every: int = 0, timeout: float | None = None, progress: bool = True, client=None,
            namespace: str | None = None, notice: Callable[[str], None] | None = None) -> RunResult:
    """Run every task of ``graph`` that is not already done in ``root``; see the module docstring.

    The job's state lives in ``farm.layout.state_dir(root, namespace)``
    (``namespace`` defaults to the graph's name). ``notice`` receives one-line
    messages for the user (default: stderr). Raises ``LockHeld`` when another
    driver runs the same job.

    Example
    -------
    >>> result = execute(plan(spec), spec.output)      # doctest: +SKIP
    >>> result.ok                                      # doctest: +SKIP
    True
    """
    t0 = time.time()
    say = notice or _say
    root = os.path.abspath(root)
    os.makedirs(root, exist_ok=True)
    ns = graph.name if namespace is None else namespace
    sd = state_dir(root, ns)
    stop = _Interrupts()
    with stop, JobLock(sd) as lock:
        if lock.took_over is not None:
            say(f"took over the lock of a driver that is gone ({lock.took_over.describe()})")
        _migrate_legacy(root, sd, graph.name)
        removed = _remove_leftovers(root)
        if removed:
            say(f"removed {len(removed)} temporary file(s) left by writers that died")
        journal = Journal(sd)
        try:
            return _run(graph, root, sd, ns, journal, lock, stop, say, t0, cluster=cluster, scheduler=scheduler,
                        workers=workers, threads=threads, retries=retries, allow_constant=allow_constant,
                        preview_every=preview_every, timeout=timeout, progress=progress, client=client)
        finally:
            journal.close()


def _run(graph, root, sd, ns, journal, lock, stop, say, t0, *, cluster, scheduler, workers, threads, retries,
         allow_constant, preview_every, timeout, progress, client) -> RunResult:
    try:
        fps = fingerprints(graph)
        state = fold(journal.events(), graph, keep_events=False)
        known = {tid: t.last_done for tid, t in state.tasks.items() if t.last_done is not None}
        adopted = _adopt(graph, sd, journal, known, root, allow_constant)
        if adopted:
            say(f"adopted {len(adopted)} finished task(s) that workers had recorded but the journal had not")
            state = fold(journal.events(), graph, keep_events=False)
        stop.check()
        records = {tid: t.last_done for tid, t in state.tasks.items() if t.state == "done" and t.last_done is not None}
        already = resume_state(graph, records, root, allow_constant=allow_constant, journal=journal, check=stop.check)
        remove_dead_writers(sd)
        write_graph(graph, os.path.join(sd, GRAPH_NAME))
        stop.check()
    except _Stopped:
        return RunResult(len(graph), 0, interrupted=True, seconds=time.time() - t0)
    sched = Schedule(graph, done=set(already), retries=retries, order=_order(graph, preview_every))
    if sched.is_finished():
        return RunResult(len(graph), len(already), seconds=time.time() - t0, adopted=tuple(adopted))

    journal.append(RunStarted(time.time(), graph.name, ns, len(graph), sched.todo, os.getpid(), socket.gethostname()))
    bar = _Progress(len(graph) - len(already), enabled=progress)
    driver = None
    interrupted = False
    try:
        if client is not None:
            driver = _Driver(client, graph, root, sd, sched, journal, lock, stop, bar, fps, allow_constant, timeout)
            interrupted = driver.run()
        else:
            local = not (scheduler or (cluster is not None and (cluster.address or cluster.jobqueue)))
            if local:
                _prepare_renderers(sched, bar.say if progress else say)
            stop.check()
            with open_client(cluster, scheduler=scheduler, workers=workers, threads=threads) as c:
                stop.check()
                bar.dashboard(c)
                _check_shared_output(c, sd, cluster, scheduler)
                driver = _Driver(c, graph, root, sd, sched, journal, lock, stop, bar, fps, allow_constant, timeout,
                                 local=local)
                interrupted = driver.run()
    except (_Stopped, KeyboardInterrupt):
        interrupted = True
    finally:
        bar.close()
        done = driver.done if driver else []
        journal.append(RunEnded(time.time(), interrupted, len(done), len(sched.failed)))
    return RunResult(len(graph), len(already), tuple(done), tuple(sorted(sched.failed)), tuple(sorted(sched.blocked)),
                     interrupted, time.time() - t0, driver.errors if driver else {}, tuple(adopted))


def _prepare_renderers(sched: Schedule, say: Callable[[str], None]) -> None:
    """Let each renderer class the remaining tasks use get ready once (e.g. fill numba's cache),
    so local workers load compiled code instead of each compiling it side by side. When that takes
    a while (the first run on a machine compiles for a minute or more), the user is told."""
    kinds = {type(t.params["renderer"]) for tid, t in sched.tasks.items()
             if t.kind == "render" and tid not in sched.done and "renderer" in t.params}
    for cls in kinds:
        prepare = getattr(cls, "prepare", None)
        if not callable(prepare):
            continue
        start = time.monotonic()
        timer = threading.Timer(1.0, say, ("compiling the renderer (first run only; a minute or more)…",))
        timer.daemon = True
        timer.start()
        try:
            prepare()
        finally:
            timer.cancel()
        if time.monotonic() - start > 1.0:
            say(f"renderer ready ({time.monotonic() - start:.0f} s)")


def _order(graph: TaskGraph, every: int) -> dict[str, int]:
    frames = sorted({t.frame for t in graph if t.frame is not None})
    rank = {f: i for i, f in enumerate(preview_order(frames, every))}
    return {t.id: (rank.get(t.frame, -1) + 1) * len(graph) + i for i, t in enumerate(graph)}


class _Driver:
    """The submit/collect loop of one run (see the module docstring)."""

    def __init__(self, client, graph, root, sd, sched: Schedule, journal: Journal, lock: JobLock, stop: _Interrupts,
                 bar, fps, allow_constant, timeout, local: bool = False):
        self.client, self.graph, self.root, self.sd = client, graph, root, sd
        self.sched, self.journal, self.lock, self.stop, self.bar = sched, journal, lock, stop, bar
        self.fps, self.allow_constant, self.timeout = fps, allow_constant, timeout
        self.token = uuid.uuid4().hex[:8]
        self.live: dict[str, tuple[str, int, object]] = {}  # key → (task id, attempt, future)
        self.finished: queue.SimpleQueue = queue.SimpleQueue()
        self.tail = CommitTail(sd)
        self.tail.skip_to_end()  # what is there now was adopted (or refused) before the run
        self.committed: dict[tuple[str, int], Done] = {}
        self.started: set[tuple[str, int]] = set()
        self.done: list[str] = []
        self.errors: dict[str, str] = {}
        self.keys: dict[tuple[str, int], str] = {}  # (task id, attempt) → key, while live
        self._window = 0
        self._slots = 1
        self._sized = 0.0
        self._mean = 1.0  # seconds per task, learnt from the commit records
        self.local = local
        self._no_workers: float | None = None
        self._told = False

    # -- the loop -----------------------------------------------------------------------------------
    def run(self) -> bool:
        """Run until everything is done, failed or blocked (False), or until interrupted (True)."""
        while not self.stop.requested:
            self._top_up()
            if not self.live:  # nothing running and nothing ready: every task is done, failed or blocked
                return False
            batch = self._wait(0.25)
            if batch:
                self._handle(batch)
            self.lock.refresh()
            self.bar.update(len(self.done), len(self.sched.failed), len(self.live))
        self._drain()
        return True

    def _wait(self, seconds: float) -> list:
        try:
            first = self.finished.get(timeout=seconds)
        except queue.Empty:
            return []
        batch = [first]
        while True:
            try:
                batch.append(self.finished.get_nowait())
            except queue.Empty:
                return batch

    # -- submitting -----------------------------------------------------------------------------------
    def _window_size(self) -> int:
        """About two tasks per worker thread, more when tasks are so short that two would leave workers idle."""
        now = time.monotonic()
        if now - self._sized >= 1.0 or not self._window:
            self._sized = now
            try:
                slots = sum(self.client.nthreads().values())
            except Exception:  # the scheduler is busy or going away: keep the last size
                slots = 0
            if slots:
                self._slots = slots
                per_slot = max(2, min(32, int(0.25 / max(self._mean, 1e-3)) + 1))
                self._window = slots * per_slot
                self._no_workers = None
            else:
                self._check_workers(now)
            self._window = self._window or 2
        return self._window

    def _check_workers(self, now: float) -> None:
        """No worker at all: say so after a while; a local cluster that lost every worker for good is an error."""
        if self._no_workers is None:
            self._no_workers = now
        elif self.local and now - self._no_workers > NO_WORKERS_SECONDS:
            raise ClusterError(f"every local worker died and none came back for {NO_WORKERS_SECONDS:.0f} s")
        elif not self.local and now - self._no_workers > NO_WORKERS_SECONDS and not self._told:
            self._told = True
            _say(f"waiting for workers: the scheduler has had none for {NO_WORKERS_SECONDS:.0f} s")

    def _top_up(self) -> None:
        window = self._window_size()
        room = window - len(self.live)
        if room <= 0 or (room < window // 4 and len(self.live) > self._slots):
            return  # every worker thread still has work queued: submit a bigger batch later, in one message
        ready = self.sched.pop_ready(room)
        if not ready:
            return
        where = {}
        avoid = self.sched.avoided_workers
        elsewhere = {t.id: self.sched.retry_elsewhere(t.id) for t in ready}
        workers = None
        if avoid or any(elsewhere.values()):
            workers = list(self.client.scheduler_info(n_workers=-1)["workers"])
        if avoid:
            allowed = [w for w in workers if w not in avoid]
            if allowed:
                where = {"workers": allowed, "allow_other_workers": False}
        from .worker import run_attempt

        # One client.map per priority: a batch costs one message, not one per task. A task tried again
        # after failing on some workers goes alone, to the others, strictly (a loose restriction lets an
        # idle worker steal it back; should those workers die, dask gives it back, uncounted). With no
        # other worker it goes anywhere.
        groups = [([t], {"workers": [w for w in (where.get("workers") or workers) if w not in elsewhere[t.id]],
                         "allow_other_workers": False})
                  for t in ready if elsewhere[t.id]]
        groups = [(b, w if w["workers"] else where) for b, w in groups]
        plain = [t for t in ready if not elsewhere[t.id]]
        groups += [([t for t in plain if t.priority == p], where) for p in sorted({t.priority for t in plain}, reverse=True)]
        for batch, place in groups:
            priority = batch[0].priority
            attempts = [self.sched.attempts[t.id] for t in batch]
            for t, a in zip(batch, attempts):
                self.journal.append(Submitted(time.time(), t.id, a))
            keys = [f"{t.kind}-{t.id}#{a}-{self.token}" for t, a in zip(batch, attempts)]
            futures = self.client.map(run_attempt, batch, attempts, [self.fps[t.id] for t in batch], root=self.root,
                                      state_dir=self.sd, allow_constant=self.allow_constant, timeout=self.timeout,
                                      run=self.token,
                                      key=keys, pure=False, priority=priority, **place)
            for t, a, k, fut in zip(batch, attempts, keys, futures):
                self.live[k] = (t.id, a, fut)
                self.keys[(t.id, a)] = k
                fut.add_done_callback(self.finished.put)

    # -- collecting -----------------------------------------------------------------------------------
    def _read_tail(self, rescan: bool = False) -> None:
        """New start and commit lines of this run (``rescan``: look for commit files of new workers too)."""
        for run, r in self.tail.read(rescan):
            if run != self.token:
                continue  # another run's (a worker left over from a driver that died): adopted by the next run
            if isinstance(r, Started):
                if (r.task, r.attempt) in self.keys:  # still ours to settle
                    self.started.add((r.task, r.attempt))
                    self.sched.started(r.task, time.time())
            else:
                self.committed[(r.task, r.attempt)] = r
                if r.start is not None and r.end is not None:
                    self._mean = 0.8 * self._mean + 0.2 * max(0.0, r.end - r.start)

    def _handle(self, batch: list) -> None:
        _pause("batch")
        self._read_tail()
        first = True
        for fut in batch:
            entry = self.live.pop(fut.key, None)
            if entry is None:
                continue  # handled already (drained)
            tid, attempt, _ = entry
            self.keys.pop((tid, attempt), None)
            self._settle(fut, tid, attempt)
            fut.release()
            if first:
                first = False
                _pause("journal")

    def _settle(self, fut, tid: str, attempt: int) -> None:
        record = self.committed.pop((tid, attempt), None)
        if record is None and fut.status == "finished":
            record = self._record_of(fut, tid, attempt)
        if record is None and (tid, attempt) not in self.started:
            self._read_tail(rescan=True)  # a start line written just before the worker died
            record = self.committed.pop((tid, attempt), None)
        started = (tid, attempt) in self.started
        self.started.discard((tid, attempt))
        if record is not None:
            # Committed by the worker: done, whatever dask says of the future (its worker may have died since).
            self._finished(tid, record)
            return
        if fut.status == "finished":  # finished but no record could be had: run it again, counted
            self._lost(tid, attempt, None, "its result was lost before it was recorded")
            return
        exc = self._exception(fut)
        from distributed.scheduler import KilledWorker

        if fut.status == "cancelled" or isinstance(exc, KilledWorker):
            worker = getattr(getattr(exc, "last_worker", None), "address", None)
            if started:
                self._lost(tid, attempt, worker, self._death_reason(tid))
            else:
                self._given_back(tid, attempt, worker)
            return
        self._failed(tid, attempt, exc)

    def _record_of(self, fut, tid: str, attempt: int) -> Done | None:
        """The commit record of a finished future: from the commit files (a file system slow to show it
        is given a moment; the future itself carries nothing)."""
        for delay in (0.0, 0.05, 0.2):
            time.sleep(delay)
            self._read_tail(rescan=True)
            rec = self.committed.pop((tid, attempt), None)
            if rec is not None:
                return rec
        try:
            data = fut.result(timeout=5)
        except Exception:  # the worker holding it died: it is lost
            return None
        rec = Done.from_json(data) if isinstance(data, dict) else None
        return rec if isinstance(rec, Done) else None

    def _exception(self, fut) -> BaseException:
        try:
            exc = fut.exception(timeout=5)
        except Exception as e:  # cancelled, or the scheduler is gone
            return e
        return exc if exc is not None else RuntimeError("failed without an error (dask gave none)")

    def _death_reason(self, tid: str) -> str:
        log = os.path.join(self.root, "logs", f"{tid}.log")
        try:
            with open(log, encoding="utf-8") as fh:
                if "timed out after" in fh.read():
                    return "timed out (the worker running it was stopped)"
        except OSError:
            pass
        return "the worker running it died"

    def _finished(self, tid: str, r: Done) -> None:
        self.journal.append(Done(time.time(), tid, r.attempt, r.worker, r.start, r.end, r.outputs, r.fingerprint,
                                 r.meta))
        self.sched.finished(tid)
        self.done.append(tid)

    def _lost(self, tid: str, attempt: int, worker: str | None, reason: str) -> None:
        """The task had started when its worker died: an attempt by our policy; retried or failed."""
        self.journal.append(Lost(time.time(), tid, attempt, worker, reason))
        outcome = self.sched.lost(tid)
        if outcome.action == "failed":
            self._final(tid, attempt, reason, worker, None, True, outcome)

    def _given_back(self, tid: str, attempt: int, worker: str | None) -> None:
        """The task's worker died before it started it: queue it again, without counting an attempt."""
        self.journal.append(Lost(time.time(), tid, attempt, worker, "its worker died before it started (not counted)"))
        self.sched.requeue(tid)  # the next submission is this same attempt

    def _failed(self, tid: str, attempt: int, exc: BaseException) -> None:
        from .worker import TaskFailed

        message = exc.message if isinstance(exc, TaskFailed) else (str(exc).strip() or type(exc).__name__)
        retryable = bool(getattr(exc, "retryable", False))
        worker = getattr(exc, "worker", None)
        log = getattr(exc, "log", None)
        if log and not os.path.exists(log):
            log = None
        if self.sched.worker_failed(worker, tid, retryable):
            _say(f"{worker} failed {BAD_WORKER_FAILURES} different tasks: it gets no more tasks of this job")
        outcome = self.sched.failed_attempt(tid, retryable)
        if outcome.action == "failed":
            self._final(tid, attempt, message, worker, log, retryable, outcome)
        else:
            self.journal.append(Failed(time.time(), tid, attempt, message, worker, log, retryable, False))

    def _final(self, tid, attempt, message, worker, log, retryable, outcome) -> None:
        self.journal.append(Failed(time.time(), tid, attempt, message, worker, log, retryable, True))
        self.errors[tid] = message
        for b in outcome.blocked:
            self.journal.append(Blocked(time.time(), b, tid))

    # -- interrupt ----------------------------------------------------------------------------------------
    def _drain(self) -> None:
        """Stop submitting; give the running tasks a few seconds; journal whatever finished."""
        deadline = time.monotonic() + DRAIN_SECONDS
        self._read_tail(rescan=True)
        waiting = [(k, fut) for k, (tid, a, fut) in self.live.items() if (tid, a) not in self.started]
        if waiting:  # not started anywhere yet: nothing to wait for
            try:
                self.client.cancel([f for _, f in waiting], force=True)
            except Exception:  # the cluster may be going away; the futures are dropped below anyway
                pass
        running = {k for k, (tid, a, _) in self.live.items() if (tid, a) in self.started}
        while running & set(self.live) and time.monotonic() < deadline and not self.stop.urgent:
            batch = self._wait(0.1)
            if batch:
                self._handle(batch)
            self._read_tail()
            for k, (tid, a, fut) in list(self.live.items()):
                if (tid, a) in self.committed:
                    del self.live[k]
                    self.keys.pop((tid, a), None)
                    self._finished(tid, self.committed.pop((tid, a)))
                    fut.release()
        self._read_tail(rescan=True)
        for k, (tid, a, fut) in list(self.live.items()):
            rec = self.committed.pop((tid, a), None)
            if rec is not None:
                self._finished(tid, rec)
            fut.release()
        self.live.clear()
        self.keys.clear()


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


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

    def say(self, message: str) -> None:
        if self._p is not None:
            self._p.console.print(message)
        else:
            _say(message)

    def dashboard(self, client) -> None:
        """The dashboard's address, only when the scheduler really serves one: dask always runs an HTTP
        server, but the dashboard pages need bokeh where the scheduler runs."""
        if self._p is None:
            return
        try:
            served = client.run_on_scheduler(_has_bokeh)
        except Exception:  # no answer: say nothing rather than print a dead link
            served = False
        link = getattr(client, "dashboard_link", None)
        if served and link:
            self._p.console.print(f"dask dashboard: {link}")

    def update(self, done: int, failed: int, running: int) -> None:
        if self._p is not None:
            self._p.update(self._id, completed=done + failed,
                           status=f"done {done}  failed {failed}  running {running}")

    def close(self) -> None:
        if self._p is not None:
            self._p.stop()
