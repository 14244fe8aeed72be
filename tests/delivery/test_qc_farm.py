"""QC on the farm, on real LocalClusters: frame statistics journaled with each frame, the requeue policy
(a failing frame is rendered once more on the other worker, then fails for good and blocks only what needs
it), and the qc task over a clean rendered dome sequence."""
from __future__ import annotations

import dataclasses
import json
import os

import pytest

from delivery.qc import QcSettings
from farm import Journal, execute, load_spec
from farm.errors import FrameQcError
from farm.events import Blocked, Done, Failed
from farm.layout import state_dir
from farm.tasks.qc import TASK_ATTEMPT, failed_report_path, frame_qc, report_path
from jobs import plan
from jobs.graph import Task, TaskGraph

DOME = """\
name: qcdome
output: out
frames: 0-5
terrain:
  fbm: {seed: 5, size: 65, cell: 30, height: 600}
camera:
  keyframes:
    - {frame: 0, position: [600, 500, 1100], heading: 20, pitch: 0}
    - {frame: 5, position: [900, 800, 1050], heading: 35, pitch: 0}
view:
  fisheye: {size: 96, face_size: 48, aperture: 180, tilt: 30, keep_faces: false}
render:
  engine: builtin
  format: exr
cluster:
  local: {workers: 2, threads: 1}
"""


def _events(root, name):
    return list(Journal(state_dir(root, name)).events())


def _qc_task(graph: TaskGraph, name: str, frames, layout="fisheye", qc=None) -> Task:
    finals = {t.frame: t for t in graph if t.kind == "assemble" and t.frame in set(frames)}
    return Task(f"qc.{name}", "qc", None, {"qc": qc or QcSettings(), "frames": tuple(frames), "views": ("main",),
                                           "layout": layout, "deliverable": {"name": name}},
                inputs=tuple(finals[f].outputs[0] for f in frames), deps=tuple(finals[f].id for f in frames))


@pytest.fixture(scope="module")
def dome(tmp_path_factory):
    d = tmp_path_factory.mktemp("qcdome")
    (d / "qcdome.yaml").write_text(DOME)
    spec = load_spec(d / "qcdome.yaml")
    graph = plan(spec)
    frames = list(spec.frames)
    # frame 2 fails its picture checks whatever renders it: every pixel counts as clipped at level 0
    bad = QcSettings(requeue=True, clip_level=0.0, clipped_share=0.0)
    tasks = [dataclasses.replace(t, params={**t.params, "qc": bad}) if t.kind == "assemble" and t.frame == 2
             else dataclasses.replace(t, params={**t.params, "qc": QcSettings(requeue=True)})
             if t.kind == "assemble" else t for t in graph]
    graph = TaskGraph(tuple(tasks), name=graph.name, meta=graph.meta)
    graph = TaskGraph(graph.tasks + (_qc_task(graph, "all", frames), _qc_task(graph, "clean", [0, 1, 3, 4, 5])),
                      name=graph.name, meta=graph.meta)
    result = execute(graph, spec.output, spec.cluster, retries=2, progress=False)
    return spec, graph, result


def test_stats_are_journaled_with_each_frame(dome):
    spec, graph, result = dome
    done = {e.task: e for e in _events(spec.output, "qcdome") if isinstance(e, Done)}
    for t in graph:
        if t.kind == "assemble" and t.frame != 2:
            st = done[t.id].meta["qc"]
            assert st["pixels"] == sum(1 for i in range(96) for j in range(96)
                                       if (2 * (j + .5) / 96 - 1) ** 2 + (1 - 2 * (i + .5) / 96) ** 2 <= 1)
            assert 0 < st["mean_luminance"] < 1 and st["nan"] == 0 and st["black_share"] < 0.5


def test_a_failing_frame_is_rendered_again_on_the_other_worker_then_blocks_only_its_deliverable(dome):
    spec, graph, result = dome
    events = _events(spec.output, "qcdome")
    bad = next(t.id for t in graph if t.kind == "assemble" and t.frame == 2)
    fails = [e for e in events if isinstance(e, Failed) and e.task == bad]
    assert [(f.attempt, f.retryable, f.final) for f in fails] == [(1, True, False), (2, False, True)]
    assert fails[0].worker != fails[1].worker and "clipped" in fails[0].error and "again" in fails[1].error
    assert set(result.failed) == {bad}
    assert {e.task for e in events if isinstance(e, Blocked)} == {"qc.all"}
    assert "qc.clean" in result.done
    assert not os.path.exists(os.path.join(spec.output, graph.by_id()[bad].outputs[0]))  # never written


def test_a_clean_rendered_dome_sequence_passes(dome):
    spec, graph, result = dome
    report = json.loads(open(os.path.join(spec.output, "qc", "clean.json")).read())
    assert report["passed"] is True
    checks = {c["name"]: c for c in report["views"]["main"]["checks"]}
    assert checks["seams"]["skipped"] is None and 0.5 < checks["seams"]["value"] < QcSettings().seam_ratio
    assert checks["flicker"]["value"] is not None and checks["flicker"]["value"] < QcSettings().flicker
    assert report["views"]["main"]["layout"] == "fisheye (aperture 180, tilt 30)"  # read from the EXR
    done = {e.task: e for e in _events(spec.output, "qcdome") if isinstance(e, Done)}
    assert done["qc.clean"].meta["qc"]["passed"] is True
    assert done["qc.clean"].meta["qc"]["report"] == "qc/clean.json"


def test_qc_task_failure_blocks_and_keeps_the_report(dome, tmp_path):
    """A sequence with a black frame: the qc task fails (not retried), its report (beside the output's name,
    which a previous good report keeps) says which frame; once the frames are good the failed report goes."""
    from farm.worker import TaskFailed, run_task
    from projections.imageio import read_image, write_frame

    spec, graph, _ = dome
    root = str(tmp_path)
    paths = []
    for f in (0, 1, 3, 4, 5):
        img = read_image(os.path.join(spec.output, f"qcdome.{f:04d}.exr"))
        rgb = img.pixels[..., :3] * (0.0 if f == 3 else 1.0)
        rel = f"frames/d.{f:04d}.exr"
        os.makedirs(os.path.join(root, "frames"), exist_ok=True)
        write_frame(os.path.join(root, rel), {"rgb": rgb}, ("rgb",), dict(img.metadata))
        paths.append(rel)
    task = Task("qc.black", "qc", None, {"qc": QcSettings(), "frames": (0, 1, 3, 4, 5), "layout": "fisheye"},
                inputs=tuple(paths))
    with pytest.raises(TaskFailed) as info:
        run_task(task, root)
    assert not info.value.retryable and "frame 3: black" in info.value.message
    assert not os.path.exists(report_path(task, root))
    report = json.loads(open(failed_report_path(report_path(task, root))).read())
    black = next(c for c in report["views"]["main"]["checks"] if c["name"] == "black")
    assert [f["frame"] for f in black["flagged"]] == [3] and black["value"] == 1.0
    good = dataclasses.replace(task, inputs=tuple(p for p in paths if "0003" not in p), params={**task.params,
                               "frames": (0, 1, 4, 5)})
    assert run_task(good, root)["meta"]["qc"]["passed"] is True
    assert os.path.exists(report_path(task, root)) and not os.path.exists(failed_report_path(report_path(task, root)))


def test_frame_qc_policy_by_attempt():
    import numpy as np

    task = Task("assemble.0007", "assemble", 7, {"qc": QcSettings(requeue=True)}, outputs=("f.0007.exr",))
    black = np.zeros((8, 8, 3), np.float32)
    with pytest.raises(FrameQcError) as first:
        frame_qc(task, black)
    assert first.value.retryable and first.value.path == "f.0007.exr"
    token = TASK_ATTEMPT.set(2)
    try:
        with pytest.raises(FrameQcError) as second:
            frame_qc(task, black)
    finally:
        TASK_ATTEMPT.reset(token)
    assert not second.value.retryable
    import pickle

    again = pickle.loads(pickle.dumps(second.value))
    assert (again.path, again.retryable) == ("f.0007.exr", False)
    quiet = dataclasses.replace(task, params={"qc": QcSettings()})
    assert frame_qc(quiet, black)["problems"][0].startswith("black")


def test_schedule_remembers_where_a_task_failed():
    from farm.schedule import Schedule

    g = TaskGraph((Task("a", "probe", 0, {}), Task("b", "probe", 1, {})), name="g")
    s = Schedule(g)
    s.pop_ready()
    s.worker_failed("tcp://w1", "a", retryable=True)
    s.failed_attempt("a", retryable=True)
    s.worker_failed("tcp://w2", "b", retryable=False)  # bad input says nothing about the worker
    s.failed_attempt("b", retryable=False)
    assert s.retry_elsewhere("a") == {"tcp://w1"} and s.retry_elsewhere("b") == frozenset()


@pytest.mark.slow  # kills a worker and waits for dask to hand the task back
def test_a_retry_pinned_to_a_worker_that_dies_is_placed_again(tmp_path):
    """X fails on one worker, so its retry may go only to the other, busy with L; that worker is killed.
    The strictly placed retry does not wait for a worker that is gone: it comes back unstarted
    (uncounted) and runs on a worker that is there; X runs exactly twice and the job finishes."""
    import threading
    import time

    import psutil

    from farm.cluster import open_client

    root = str(tmp_path)
    marks = os.path.join(root, ".farm", "probe-attempts")
    graph = TaskGraph((Task("probe.L", "probe", 0, {"seconds": 6.0}, outputs=("out/L.txt",)),
                       Task("probe.X", "probe", 1, {"fail_until": 2, "seconds": 0.3}, outputs=("out/X.txt",))),
                      name="pins")

    def lines(name):
        try:
            return open(os.path.join(marks, name)).read().split()
        except FileNotFoundError:
            return []

    with open_client(None, workers=2) as client:
        client.wait_for_workers(2, timeout=60)  # X and L start side by side, not queued on one worker
        result = {}
        runner = threading.Thread(target=lambda: result.update(r=execute(graph, root, client=client, progress=False,
                                                                         retries=3)), daemon=True)
        runner.start()
        deadline = time.time() + 60
        while time.time() < deadline and not (lines("probe.L") and lines("probe.X")):
            time.sleep(0.05)
        log = os.path.join(root, "logs", "probe.X.log")
        while time.time() < deadline and not os.path.exists(log):  # X's first attempt has failed
            time.sleep(0.05)
        assert os.path.exists(log), "X did not fail"
        time.sleep(1.0)  # the driver has submitted the retry, pinned to L's worker
        psutil.Process(int(lines("probe.L")[0])).kill()  # the worker running L, where X's retry waits
        runner.join(90)
        assert not runner.is_alive(), "the run waited for a worker that is gone"
    assert result["r"].ok, result["r"]
    story = "\n".join(repr(e) for e in _events(root, "pins")) + f"\nL {lines('probe.L')} X {lines('probe.X')}"
    assert len(lines("probe.X")) == 2, story  # failed once, ran once more: the stranded submission never started
