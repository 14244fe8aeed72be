"""Faults on real LocalClusters with real signals: finished work is never done twice, a fault costs
at most the work in flight, locks, namespaces, leftovers, bad outputs, deterministic errors."""
import glob
import json
import os
import signal
import subprocess
import sys
import threading
import time

import psutil
import pytest

from farm import execute
from farm.cluster import open_client
from farm.commits import read_commits
from farm.journal import Journal
from farm.layout import state_dir
from farm.lock import JobLock, LockHeld
from farm.state import fold
from farm.worker import run_task
from jobs.graph import Task, TaskGraph, fingerprints


def probes(n, seconds=0.0, name="probes", special=None, prefix="out"):
    special = special or {}
    return TaskGraph(tuple(Task(f"probe.{i:03d}", "probe", i, {"seconds": seconds, **special.get(i, {})},
                                outputs=(f"{prefix}/p{i:03d}.txt",)) for i in range(n)), name=name)


def state_of(root, name="probes"):
    return fold(Journal(state_dir(str(root), name)).events())


def starts(root):
    """How many times each probe task started (each start appends a line to its mark file)."""
    marks = os.path.join(str(root), ".farm", "probe-attempts")
    return {n: sum(1 for _ in open(os.path.join(marks, n))) for n in os.listdir(marks)} if os.path.isdir(marks) else {}


@pytest.fixture(scope="module")
def client():
    with open_client(None, workers=2) as c:
        yield c


# -- a driver in its own process, for signals ----------------------------------------------------------
DRIVER = """
import sys
from farm import execute
from jobs.graph import Task, TaskGraph
if __name__ == "__main__":
    root, n, seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    g = TaskGraph(tuple(Task(f"probe.{i:03d}", "probe", i, {"seconds": seconds}, outputs=(f"out/p{i:03d}.txt",))
                        for i in range(n)), name="chaos")
    r = execute(g, root, workers=2, progress=False, retries=2)
    sys.exit(130 if r.interrupted else 0 if r.ok else 1)
"""


def start_driver(root, n, seconds, env=None):
    return subprocess.Popen([sys.executable, "-c", DRIVER, str(root), str(n), str(seconds)], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            env={**os.environ, **(env or {})})


def done_count(root, name="chaos"):
    try:
        return sum(e.name in ("done", "adopted") for e in Journal(state_dir(str(root), name)).events())
    except Exception:  # the journal is being written: count again in a moment
        return 0


def workers_of(pid):
    try:
        return [p for p in psutil.Process(pid).children(recursive=True) if "spawn_main" in " ".join(p.cmdline())]
    except psutil.Error:
        return []


def ignores_sigint(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            mask = next(int(line.split()[1], 16) for line in fh if line.startswith("SigIgn"))
    except (OSError, StopIteration):
        return False
    return bool(mask & (1 << (signal.SIGINT - 1)))


class Chaos(threading.Thread):
    """Kills a worker of the driver ``proc`` every ``every`` completions until ``stop_at`` are journaled."""

    def __init__(self, proc, root, every, stop_at):
        super().__init__(daemon=True)
        self.proc, self.root, self.every, self.stop_at = proc, root, every, stop_at
        self.kills = 0
        self.seen: set[int] = set()
        self.halt = threading.Event()

    def run(self):
        next_kill = done_count(self.root) + self.every
        while not self.halt.is_set() and self.proc.poll() is None:
            n = done_count(self.root)
            ws = workers_of(self.proc.pid)
            self.seen.update(p.pid for p in ws)
            if n >= self.stop_at:
                return
            ready = [p for p in ws if ignores_sigint(p.pid)]  # started (its preload ran): not one still starting
            if n >= next_kill and ready:
                ready[0].kill()
                self.kills += 1
                next_kill = n + self.every
            time.sleep(0.03)


def wait_for(predicate, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def mtimes(root):
    return {p: os.stat(p).st_mtime_ns for p in glob.glob(os.path.join(str(root), "out", "*.txt"))}


def journaled_or_committed(root, name="chaos"):
    sd = state_dir(str(root), name)
    return fold(Journal(sd).events()).done() | {r.task for r in read_commits(sd)}


@pytest.mark.slow  # three driver starts and about ten worker restarts: ~45 s on 2 cores
def test_worker_kills_a_driver_kill_and_an_interrupt_in_one_job(tmp_path):
    n, faults = 150, 0
    finished: dict[str, int] = {}  # output → mtime when its task was known finished

    def note_finished():
        known = journaled_or_committed(tmp_path)
        for path, mtime in mtimes(tmp_path).items():
            tid = "probe." + os.path.basename(path)[1:4]
            if tid in known:
                finished.setdefault(path, mtime)

    # 1. worker kills, then the driver is SIGKILLed
    proc = start_driver(tmp_path, n, 0.04)
    chaos = Chaos(proc, tmp_path, every=15, stop_at=45)
    chaos.start()
    assert wait_for(lambda: done_count(tmp_path) >= 45, 90), proc.stderr.read() if proc.poll() is not None else ""
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    chaos.join()
    time.sleep(0.5)  # orphaned workers may still finish (and commit) what they were running
    for pid in chaos.seen:
        try:
            psutil.Process(pid).kill()
        except psutil.Error:
            pass
    faults += chaos.kills + 1
    note_finished()

    # 2. more worker kills, then Ctrl-C as a terminal sends it: to the whole process group (once the
    # restarted workers are up: one still starting would die of it, as any Python program would)
    proc = start_driver(tmp_path, n, 0.04)
    chaos = Chaos(proc, tmp_path, every=15, stop_at=80)
    chaos.start()
    assert wait_for(lambda: done_count(tmp_path) >= 80, 90)
    chaos.join()
    assert wait_for(lambda: len(workers_of(proc.pid)) == 2 and all(ignores_sigint(p.pid) for p in workers_of(proc.pid)),
                    30)
    os.killpg(proc.pid, signal.SIGINT)
    sent = time.time()
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert time.time() - sent < 10
    assert "Traceback" not in err
    faults += chaos.kills + 1
    note_finished()

    # 3. more worker kills, to the end
    proc = start_driver(tmp_path, n, 0.04)
    chaos = Chaos(proc, tmp_path, every=15, stop_at=n + 1)
    chaos.start()
    _, err = proc.communicate(timeout=120)
    chaos.join()
    faults += chaos.kills
    assert proc.returncode == 0, err
    assert faults >= 5

    state = state_of(tmp_path, "chaos")
    assert all(t.state == "done" for t in state.tasks.values()) and len(state.tasks) == n
    for i in range(n):
        assert (tmp_path / f"out/p{i:03d}.txt").read_text() == f"probe.{i:03d} \n"
    # nothing finished ran twice: by the journal, and by the files' times
    assert [t.id for t in state.tasks.values() if t.executions != 1] == []
    now = mtimes(tmp_path)
    assert [p for p, m in finished.items() if now[p] != m] == []
    # a fault costs at most the work in flight (2 workers × 1 thread)
    started = sum(starts(tmp_path).values())
    print(f"chaos: {n} tasks, {faults} faults, {started} task starts, {len(finished)} outputs known finished mid-way")
    assert started <= n + 2 * faults, (started, faults)
    assert not glob.glob(str(tmp_path / "out" / ".*farmtmp*"))


@pytest.mark.parametrize("stage", ["batch", "journal"])
def test_interrupt_while_a_batch_is_handled_loses_nothing(tmp_path, stage):
    proc = start_driver(tmp_path, 40, 0.05, env={"TGS_FARM_TEST_PAUSE": f"{stage}:1.5"})
    line = ""
    while "test pause" not in line:
        line = proc.stderr.readline()
        assert line or proc.poll() is None, "the driver ended before the pause"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    sd = state_dir(str(tmp_path), "chaos")
    committed = {r.task for r in read_commits(sd)}
    done = fold(Journal(sd).events()).done()
    assert committed and committed <= done  # every completion the workers recorded is journaled
    if stage == "batch":  # and a resume renders nothing that was finished
        before = mtimes(tmp_path)
        proc = start_driver(tmp_path, 40, 0.05)
        _, err = proc.communicate(timeout=90)
        assert proc.returncode == 0, err
        state = fold(Journal(sd).events())
        assert all(t.executions == 1 for t in state.tasks.values())
        assert all(mtimes(tmp_path)[p] == m for p, m in before.items() if "probe." + os.path.basename(p)[1:4] in done)


def test_ctrl_c_with_long_tasks_running_exits_130_within_10_s(tmp_path):
    proc = start_driver(tmp_path, 6, 60.0)
    assert wait_for(lambda: sum(starts(tmp_path).values()) >= 2, 60)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    sent = time.time()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and time.time() - sent < 10, err
    assert "Traceback" not in err
    assert fold(Journal(state_dir(str(tmp_path), "chaos")).events()).done() == set()  # nothing finished
    assert not [p for p in psutil.process_iter(["cmdline"]) if str(tmp_path) in " ".join(p.info["cmdline"] or [])]


# -- in one process, on one shared cluster ---------------------------------------------------------------
def test_deterministic_error_is_not_retried(tmp_path, client):
    graph = probes(3, special={1: {"error": "ValueError"}})
    result = execute(graph, str(tmp_path), client=client, progress=False, retries=2)
    assert result.failed == ("probe.001",)
    assert result.errors["probe.001"] == "ValueError: probe probe.001 raised ValueError on purpose"
    assert starts(tmp_path)["probe.001"] == 1
    failed = [e for e in Journal(state_dir(str(tmp_path), "probes")).events() if e.name == "failed"]
    assert [(e.attempt, e.retryable, e.final) for e in failed] == [(1, False, True)]


def test_a_bad_output_never_displaces_a_good_one(tmp_path, client):
    good = probes(1, special={0: {"text": "v1"}})
    assert execute(good, str(tmp_path), client=client, progress=False).ok
    bad = probes(1, special={0: {"empty": True}})  # a new version whose output fails verification
    result = execute(bad, str(tmp_path), client=client, progress=False, retries=0)
    assert result.failed == ("probe.000",) and "empty file" in result.errors["probe.000"]
    assert (tmp_path / "out/p000.txt").read_text() == "probe.000 v1\n"
    assert (tmp_path / "out/p000.txt.bad").read_text() == ""
    assert not glob.glob(str(tmp_path / "out" / ".*farmtmp*"))


def test_a_worker_killed_while_writing_leaves_nothing_after_the_next_run(tmp_path, client):
    slow = probes(2, special={1: {"write_seconds": 60}})

    def kill_the_writer():
        pattern = str(tmp_path / "out" / ".p001.txt.farmtmp-*")
        assert wait_for(lambda: glob.glob(pattern), 30)
        pid = int(os.path.basename(glob.glob(pattern)[0]).split("farmtmp-")[1].split("-")[-2])
        os.kill(pid, signal.SIGKILL)

    killer = threading.Thread(target=kill_the_writer)
    killer.start()
    result = execute(slow, str(tmp_path), client=client, progress=False, retries=0)
    killer.join()
    assert result.failed == ("probe.001",) and "died" in result.errors["probe.001"]
    assert glob.glob(str(tmp_path / "out" / ".p001.txt.farmtmp-*"))  # the dead writer's leftover
    notes = []
    again = execute(probes(2), str(tmp_path), client=client, progress=False, notice=notes.append)
    assert again.ok and not glob.glob(str(tmp_path / "**" / "*farmtmp*"), recursive=True)
    assert "removed 1 temporary file(s) left by writers that died" in notes


def test_commit_records_are_adopted_before_anything_is_planned(tmp_path, client):
    graph = probes(4)
    sd = state_dir(str(tmp_path), "probes")
    fps = fingerprints(graph)
    for t in graph.tasks[:3]:  # finished on a worker; the driver died before journaling them
        run_task(t, str(tmp_path), state_dir=sd, attempt=1, fingerprint=fps[t.id])
    (tmp_path / "out/p002.txt").write_text("damaged")  # a commit whose output no longer verifies
    result = execute(graph, str(tmp_path), client=client, progress=False)
    assert sorted(result.adopted) == ["probe.000", "probe.001"]
    assert sorted(result.done) == ["probe.002", "probe.003"]
    assert starts(tmp_path) == {"probe.000": 1, "probe.001": 1, "probe.002": 2, "probe.003": 1}


def test_two_runs_of_one_job_at_once(tmp_path):
    proc = start_driver(tmp_path, 30, 0.3)
    lock = os.path.join(state_dir(str(tmp_path), "chaos"), "lock")
    assert wait_for(lambda: os.path.exists(lock), 30)
    with pytest.raises(LockHeld, match=f"another farm run of this job is running \\(pid {proc.pid} on "):
        execute(probes(30, name="chaos"), str(tmp_path), workers=1, progress=False)
    os.killpg(proc.pid, signal.SIGINT)
    proc.communicate(timeout=30)
    assert proc.returncode == 130 and not os.path.exists(lock)


def test_a_dead_drivers_lock_is_taken_over(tmp_path, client):
    sd = state_dir(str(tmp_path), "probes")
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    os.makedirs(sd)
    with open(os.path.join(sd, "lock"), "w") as fh:
        json.dump({"pid": gone.pid, "host": os.uname().nodename, "start": time.time() - 60, "token": "x"}, fh)
    notes = []
    result = execute(probes(2), str(tmp_path), client=client, progress=False, notice=notes.append)
    assert result.ok and any(f"took over the lock of a driver that is gone (pid {gone.pid}" in m for m in notes)
    with JobLock(sd):  # released at the end
        with pytest.raises(LockHeld):
            JobLock(sd).acquire()


def test_two_jobs_in_one_folder_keep_their_own_state(tmp_path, client):
    a = probes(3, name="stitch-aaaa1111", prefix="a")
    b = probes(3, name="stitch-bbbb2222", prefix="b")  # the same task ids
    assert len(execute(a, str(tmp_path), client=client, progress=False).done) == 3
    assert len(execute(b, str(tmp_path), client=client, progress=False).done) == 3
    assert execute(a, str(tmp_path), client=client, progress=False).done == ()
    assert execute(b, str(tmp_path), client=client, progress=False, namespace="stitch-bbbb2222").done == ()


def test_a_legacy_journal_moves_into_its_namespace(tmp_path, client):
    graph = probes(2)
    fps = fingerprints(graph)
    legacy = tmp_path / ".farm" / "journal.jsonl"
    legacy.parent.mkdir()
    lines = [{"event": "run", "time": 1.0, "graph": "probes", "tasks": 2, "todo": 2, "pid": 1, "host": "h"}]
    for t in graph.tasks:  # as the first executor wrote them
        rec = run_task(t, str(tmp_path))
        lines.append({"event": "done", "time": 2.0, "task": t.id, "attempt": 1, "worker": "w", "start": 1.0,
                      "end": 2.0, "outputs": rec["outputs"], "meta": {"fingerprint": fps[t.id]}})
    legacy.write_text("".join(json.dumps(line) + "\n" for line in lines))
    result = execute(graph, str(tmp_path), client=client, progress=False)
    assert result.done == () and result.skipped == 2
    assert not legacy.exists() and (tmp_path / ".farm" / "probes" / "journal.jsonl").exists()


def test_farm_run_of_a_job_that_is_running_exits_2_naming_the_holder(tmp_path):
    spec = tmp_path / "held.yaml"
    spec.write_text("""\
name: held
output: out
frames: 0-0
terrain:
  fbm: {seed: 2, size: 33, cell: 30, height: 500}
camera:
  keyframes:
    - {frame: 0, position: [200, 200, 900], heading: 45, pitch: -20}
view:
  mono: {width: 16, height: 12}
render: {engine: builtin, format: png}
""")
    with JobLock(state_dir(str(tmp_path / "out"), "held")):  # this process is the live driver
        run = subprocess.run([sys.executable, "-m", "farm.cli", "run", "--no-progress", str(spec)], cwd=tmp_path,
                             capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert f"another farm run of this job is running (pid {os.getpid()} on {os.uname().nodename}" in run.stderr
    assert "Traceback" not in run.stderr and not glob.glob(str(tmp_path / "out" / "*.png"))


def test_resume_decodes_only_outputs_modified_since_they_were_recorded(tmp_path):
    from farm.events import Done
    from farm.executor import resume_state
    from farm.verify import file_record

    graph = TaskGraph((Task("f", "probe", 0, {}, outputs=("frame.0000.png",)),), name="probes")
    (tmp_path / "frame.0000.png").write_bytes(b"not a png at all")
    fp = fingerprints(graph)["f"]
    out = (file_record(str(tmp_path), "frame.0000.png"),)
    checked_after = Done(time.time(), "f", 1, "w", 0.0, time.time() + 5, out, fp)  # recorded after its last change
    assert resume_state(graph, {"f": checked_after}, str(tmp_path)) == {"f"}  # trusted: a stat, no decode
    changed_after = Done(time.time(), "f", 1, "w", 0.0, time.time() - 60, out, fp)  # modified since its record
    assert resume_state(graph, {"f": changed_after}, str(tmp_path)) == set()  # decoded, and refused
