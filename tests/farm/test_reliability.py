"""The farm under failure, on real LocalClusters: dead workers, failing tasks, timeouts, interrupts, damage."""
import os
import signal
import subprocess
import sys
import threading
import time

import psutil
import pytest

from farm import Journal, execute
from farm.layout import state_dir
from farm.state import fold
from farm.verify import verify_job
from jobs.graph import Task, TaskGraph


def journal_of(root, name="probes"):
    return Journal(state_dir(str(root), name))


def state_of(root, name="probes"):
    return fold(journal_of(root, name).events())


def probes(n, seconds=0.0, special=None):
    special = special or {}
    tasks = []
    for i in range(n):
        params = {"seconds": seconds, **special.get(i, {})}
        tasks.append(Task(f"probe.{i:03d}", "probe", i, params, outputs=(f"out/p{i:03d}.txt",)))
    return TaskGraph(tuple(tasks), name="probes")


def worker_processes():
    """Dask worker processes this test process started (its nannies spawn them)."""
    return [p for p in psutil.Process().children(recursive=True) if "spawn_main" in " ".join(p.cmdline())]


def test_sigkill_a_worker_mid_job(tmp_path):
    graph = probes(60, seconds=0.15)
    journal = journal_of(tmp_path)
    killed = []

    def killer():
        deadline = time.time() + 60
        while time.time() < deadline:
            if sum(e.get("event") == "done" for e in journal.events()) >= 12:
                victims = worker_processes()
                if victims:
                    victims[0].send_signal(signal.SIGKILL)
                    killed.append(victims[0].pid)
                return
            time.sleep(0.05)

    t = threading.Thread(target=killer)
    t.start()
    result = execute(graph, str(tmp_path), workers=2, progress=False, retries=2)
    t.join()
    assert killed, "no worker was killed"
    assert result.ok, result.errors
    for i in range(60):
        assert (tmp_path / f"out/p{i:03d}.txt").read_text().startswith(f"probe.{i:03d}")
    state = state_of(tmp_path)
    tasks = state.tasks
    assert all(t.state == "done" and t.executions == 1 for t in tasks.values())  # nothing finished ran twice
    # What the killed worker held was journaled lost and run elsewhere: as a new attempt when it had
    # started, as the same attempt when the worker died before starting it (not counted).
    assert state.lost or any(t.attempts > 1 for t in tasks.values())


def test_a_task_that_always_fails_fails_alone(tmp_path):
    graph = probes(8, special={3: {"fail": True}})
    result = execute(graph, str(tmp_path), workers=2, progress=False, retries=2)
    assert not result.ok
    assert result.failed == ("probe.003",)
    assert len(result.done) == 7
    assert "asked to fail" in result.errors["probe.003"]
    t = state_of(tmp_path).tasks["probe.003"]
    assert t.state == "failed" and t.attempts == 3 and os.path.exists(t.log)
    assert "ProbeFailure" in open(t.log).read()


def test_flaky_task_succeeds_on_retry(tmp_path):
    graph = probes(3, special={1: {"fail_until": 2}})
    result = execute(graph, str(tmp_path), workers=1, progress=False, retries=2)
    assert result.ok
    assert state_of(tmp_path).tasks["probe.001"].attempts == 2


def test_timeout_stops_a_hung_task(tmp_path):
    graph = probes(4, special={2: {"hang": True}})
    result = execute(graph, str(tmp_path), workers=2, progress=False, retries=0, timeout=3)
    assert result.failed == ("probe.002",) and len(result.done) == 3
    assert "timed out" in result.errors["probe.002"]


def test_resume_after_damage_redoes_only_that_output(tmp_path):
    graph = probes(6)
    assert execute(graph, str(tmp_path), workers=1, progress=False).ok
    (tmp_path / "out/p004.txt").write_text("")  # truncated
    checked, findings = verify_job(str(tmp_path))
    assert checked == 6 and [f.path for f in findings] == ["out/p004.txt"]
    again = execute(graph, str(tmp_path), workers=1, progress=False)
    assert again.done == ("probe.004",)
    assert (tmp_path / "out/p004.txt").read_text().startswith("probe.004")
    assert [e.reason for e in journal_of(tmp_path).events() if e.name == "invalid"] == [
        "out/p004.txt: size 0 differs from the record's 11"]
    assert verify_job(str(tmp_path))[1] == []


SPEC = """\
name: stop
output: out
frames: 0-29
terrain:
  fbm: {seed: 2, size: 65, cell: 30, height: 500}
camera:
  keyframes:
    - {frame: 0, position: [200, 200, 900], heading: 45, pitch: -20}
    - {frame: 29, position: [1500, 1500, 800], heading: 60, pitch: -20}
view:
  mono: {width: 64, height: 48}
render: {engine: builtin, format: png}
cluster:
  local: {workers: 1}
"""


def test_interrupted_run_resumes(tmp_path):
    spec = tmp_path / "stop.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "farm.cli", "run", "--no-progress", str(spec)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = journal_of(out, "stop")
    deadline = time.time() + 120
    while time.time() < deadline and sum(e.get("event") == "done" for e in journal.events()) < 5:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    first = state_of(out, "stop").done()
    assert 5 <= len(first) < 31
    assert not [p for p in os.listdir(out) if ".tmp" in p]  # no partial files left behind
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr
    tasks = state_of(out, "stop").tasks
    assert len(tasks) == 31 and all(t.state == "done" and t.executions == 1 for t in tasks.values())


def chain(text, source):
    a = Task("a", "probe", 0, {"text": text}, inputs=(str(source),), outputs=("a.txt",))
    b = Task("b", "probe", 0, {}, inputs=("a.txt",), outputs=("b.txt",), deps=("a",))
    c = Task("c", "probe", 1, {}, outputs=("c.txt",))
    return TaskGraph((a, b, c))


def test_a_changed_task_redoes_what_depends_on_it(tmp_path):
    source = tmp_path / "terrain.ter"
    source.write_text("v1")
    root = str(tmp_path / "out")
    assert execute(chain("one", source), root, workers=1, progress=False).ok
    # a new parameter upstream: the task and everything made from it run again, nothing else
    assert sorted(execute(chain("two", source), root, workers=1, progress=False).done) == ["a", "b"]
    # a file from outside the job edited in place: the same
    time.sleep(0.01)
    source.write_text("v2, longer")
    assert sorted(execute(chain("two", source), root, workers=1, progress=False).done) == ["a", "b"]
    assert execute(chain("two", source), root, workers=1, progress=False).done == ()


def test_an_output_that_fails_its_check_never_keeps_the_final_name(tmp_path):
    # The probe writes text where an image is expected: the check rejects it after it was written.
    graph = TaskGraph((Task("bad", "probe", 0, {}, outputs=("frame.0000.png",)),))
    result = execute(graph, str(tmp_path), workers=1, progress=False, retries=1)
    assert result.failed == ("bad",) and "does not decode" in result.errors["bad"]
    assert not (tmp_path / "frame.0000.png").exists() and (tmp_path / "frame.0000.png.bad").exists()
