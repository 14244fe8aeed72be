"""``farm status`` and ``farm report`` on a real job (a real LocalCluster) and on hand-written journals."""
from __future__ import annotations

import base64
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import time
from html.parser import HTMLParser

import numpy as np
import pytest

from farm import Journal, execute, load_spec
from farm.events import Done, Failed, RunEnded, RunStarted, Submitted
from farm.layout import GRAPH_NAME, state_dir
from farm.report import thumbnail, write_report
from farm.status import NoJobError, format_status, job_status
from farm.verify import FileRecord
from jobs import plan
from jobs.graph import TaskGraph, write_graph
from projections.imageio import linear_to_srgb, read_image, write_image

SPEC = """\
name: tiny
output: out
frames: 0-3
terrain:
  fbm: {seed: 3, size: 65, cell: 30, height: 600}
camera:
  keyframes:
    - {frame: 0, position: [200, 150, 1100], heading: 40, pitch: -25, fov: 70}
    - {frame: 3, position: [1200, 900, 1000], heading: 60, pitch: -20, fov: 70}
view:
  mono: {width: 32, height: 24}
render:
  engine: builtin
  format: exr
cluster:
  local: {workers: 2, threads: 1}
"""
BROKEN = "render.0099.main"
MISSING_TERRAIN = "/nonexistent/tgs-farm-test/terrain.exr"


def _graph_with_failure(spec) -> TaskGraph:
    """The spec's graph plus one render whose terrain file does not exist: a real failure on a worker."""
    graph = plan(spec)
    render = next(t for t in graph if t.kind == "render")
    bad = dataclasses.replace(render, id=BROKEN, frame=99, inputs=(MISSING_TERRAIN,), outputs=("tiny.0099.exr",), deps=())
    return TaskGraph(graph.tasks + (bad,), name=graph.name, meta=graph.meta)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    d = tmp_path_factory.mktemp("vis")
    (d / "tiny.yaml").write_text(SPEC)
    spec = load_spec(d / "tiny.yaml")
    graph = _graph_with_failure(spec)
    result = execute(graph, spec.output, spec.cluster, retries=1, progress=False)
    assert os.path.isfile(os.path.join(state_dir(spec.output, "tiny"), GRAPH_NAME))  # the planned graph, for status
    return spec, graph, result


def _copy(job, tmp_path, graph: bool = True) -> str:
    spec, _, _ = job
    root = str(tmp_path / "copy")
    shutil.copytree(spec.output, root)
    if not graph:
        os.unlink(os.path.join(state_dir(root, "tiny"), GRAPH_NAME))
    return root


# -- status of a real job ---------------------------------------------------------------------------
def _check_real_counts(st, result):
    assert st.total == 6
    assert st.counts == {"done": 5, "failed": 1, "running": 0, "pending": 0, "blocked": 0}
    assert st.by_kind["terrain"]["done"] == 1
    assert st.by_kind["render"] == {"done": 4, "failed": 1, "running": 0, "pending": 0, "blocked": 0}
    assert st.frames_done == (0, 1, 2, 3) and st.frames_range == "0-3" and st.frames_failed == (99,)
    assert st.driver == "finished" and st.alive is False and st.eta is None
    assert 0 < st.elapsed <= result.seconds + 1.0
    [f] = st.failures
    assert f.task == BROKEN and "cannot read terrain" in f.error and MISSING_TERRAIN in f.error
    assert f.log == os.path.join(st.root, "logs", f"{BROKEN}.log") and os.path.isfile(f.log)


def test_status_of_a_real_job_with_a_failure(job):
    spec, _, result = job
    assert sorted(result.failed) == [BROKEN] and len(result.done) == 5
    st = job_status(spec.output)
    assert st.graph
    _check_real_counts(st, result)
    assert len(st.executions) == 5 and all(x.end > x.start for x in st.executions)
    assert {x.task for x in st.executions} == set(result.done)
    assert len(st.workers) == 2 and all(w.startswith("tcp://") for w in st.workers)
    assert st.mean_task_seconds == pytest.approx(np.mean([x.end - x.start for x in st.executions]))
    text = format_status(st)
    assert "5/6 done, 1 failed, 0 running, 0 pending, 0 blocked" in text
    assert "frames   4/5 done: 0-3; failed or blocked: 99" in text
    assert f"failed   {BROKEN} (attempt 1): RenderError: {MISSING_TERRAIN}: cannot read terrain" in text and f"log: {st.failures[0].log}" in text


def test_status_from_the_journal_alone(job, tmp_path):
    # Without the graph file the journal still gives the counts, the failure and the runs; kinds and frames
    # need the graph (the ids are the planner's business, not parsed here).
    _, _, result = job
    st = job_status(_copy(job, tmp_path, graph=False))
    assert not st.graph and st.total == 6
    assert st.counts == {"done": 5, "failed": 1, "running": 0, "pending": 0, "blocked": 0}
    assert st.by_kind == {"task": st.counts} and st.frames == ()
    assert st.driver == "finished" and [f.task for f in st.failures] == [BROKEN]
    assert "5/6 done, 1 failed" in format_status(st)


def test_planned_tasks_not_started_are_pending(job, tmp_path):
    spec, graph, _ = job
    root = _copy(job, tmp_path)
    more = plan(dataclasses.replace(spec, frames=(0, 1, 2, 3, 4, 5)))
    write_graph(more, os.path.join(state_dir(root, "tiny"), GRAPH_NAME))
    st = job_status(root)
    assert st.total == 7
    assert st.counts == {"done": 5, "failed": 0, "running": 0, "pending": 2, "blocked": 0}
    assert st.by_kind["render"]["pending"] == 2
    assert st.frames == (0, 1, 2, 3, 4, 5) and st.frames_range == "0-3"
    assert any("1 journaled tasks are not in the planned graph" in w for w in st.warnings)


# -- status while a job runs (journals written as the executor writes them) --------------------------
def _files(*paths: str) -> tuple[FileRecord, ...]:
    return tuple(FileRecord(p, 10, "0" * 64) for p in paths)


def _live_journal(root: str, pid: int, t0: float) -> str:
    """terrain 2 s on A; renders 0 and 1 at once on A and B (1 s); render 2 failed once, retried; 3 waits.

    Returns the job's state directory."""
    sd = state_dir(root, "tiny")
    spec_file = os.path.join(os.path.dirname(root), "tiny.yaml")
    with open(spec_file, "w") as fh:
        fh.write(SPEC)
    write_graph(plan(load_spec(spec_file)), os.path.join(sd, GRAPH_NAME))
    j = Journal(sd)
    a, b = "tcp://10.0.0.1:4000", "tcp://10.0.0.2:4000"
    j.append(RunStarted(t0, "tiny", "tiny", 5, 5, pid, None))
    j.append(Submitted(t0 + 1, "terrain", 1))
    j.append(Done(t0 + 3, "terrain", 1, a, t0 + 1, t0 + 3, _files("terrain/tiny.exr")))
    for f in (0, 1, 2):
        j.append(Submitted(t0 + 3, f"render.000{f}.main", 1))
    for f, w in ((0, a), (1, b)):
        j.append(Done(t0 + 4, f"render.000{f}.main", 1, w, t0 + 3, t0 + 4, _files(f"tiny.000{f}.exr")))
    j.append(Failed(t0 + 4.5, "render.0002.main", 1, "RenderError: boom", a, None, True, False))
    j.append(Submitted(t0 + 4.5, "render.0002.main", 2))
    j.close()
    return sd


def test_status_while_running(tmp_path):
    # The run event is written now (this process must be older than the run it drives); "now" is 10 s on.
    root, t0 = str(tmp_path / "out"), time.time()
    sd = _live_journal(root, os.getpid(), t0)
    with open(os.path.join(sd, "journal.jsonl"), "a") as fh:
        fh.write('{"v": 2, "event": "done", "task": "render.00')  # the driver is halfway through a line
    st = job_status(root, now=t0 + 10)
    assert st.driver == "running" and st.alive is True and st.pid == os.getpid()
    assert st.counts == {"done": 3, "failed": 0, "running": 1, "pending": 1, "blocked": 0}
    assert st.frames_done == (0, 1) and st.failures == () and st.failed_attempts == 1
    assert st.elapsed == pytest.approx(10.0)
    assert st.slots == 2  # two renders overlapped
    # Left: render 2 (running) and render 3 (pending) at the mean render time (1 s), over 2 slots.
    assert st.eta == pytest.approx(1.0)
    assert st.mean_task_seconds == pytest.approx(4 / 3)
    text = format_status(st)
    assert "running (pid" in text and "alive" in text and "ETA 1.0 s" in text and "retries  1 failed attempts" in text
    assert st.by_worker == {"tcp://10.0.0.1:4000": {"done": 2, "failed": 1}, "tcp://10.0.0.2:4000": {"done": 1, "failed": 0}}
    assert "workers  tcp://10.0.0.1:4000: 2 done, 1 failed attempts" in text


def test_report_of_a_running_job(tmp_path):
    root = str(tmp_path / "out")
    sd = _live_journal(root, os.getpid(), time.time())
    with Journal(sd) as j:  # a journal naming a file outside OUTPUT is not followed there
        j.append(Done(time.time(), "render.0003.main", 1, "tcp://10.0.0.2:4000", time.time() - 1, time.time(),
                      _files("../outside.exr")))
    info = write_report(root)
    # The journal says frames 0, 1 and 3 are done, but this hand-made job has no files: red cells.
    assert info.thumbnails == 0 and info.bars == 4
    assert info.unreadable == ("tiny.0000.exr", "tiny.0001.exr", "../outside.exr")
    text = open(info.path, encoding="utf-8").read()
    assert "escapes the output directory" in text
    page = _parse(info.path)
    assert len(page.rects) == 4 and text.count('class="failed-attempt"') == 1
    assert "1 failed attempts were retried (by worker: tcp://10.0.0.1:4000: 1)" in text


def test_cli_status_watch_ends_with_the_run(tmp_path):
    import threading

    from click.testing import CliRunner

    from farm.cli import cli

    root = str(tmp_path / "out")
    sd = _live_journal(root, os.getpid(), time.time())

    def finish():
        time.sleep(0.5)
        with Journal(sd) as j:
            j.append(RunEnded(time.time(), False, 3, 0))

    threading.Thread(target=finish).start()
    run = CliRunner().invoke(cli, ["status", root, "--json", "--watch", "0.1"])
    assert run.exit_code == 0, run.output
    drivers = [json.loads(line)["driver"] for line in run.output.splitlines()]
    assert len(drivers) >= 2 and drivers[0] == "running" and drivers[-1] == "finished"


def test_status_when_the_driver_died(tmp_path):
    root, t0 = str(tmp_path / "out"), time.time() - 10
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    _live_journal(root, dead.pid, t0)
    st = job_status(root)
    assert st.driver == "stopped" and st.alive is False and st.eta is None
    assert st.counts["running"] == 0 and st.counts["pending"] == 2  # the submitted task will not finish


def test_a_driver_on_another_host_is_not_judged_from_here(tmp_path):
    root = str(tmp_path / "out")
    sd = _live_journal(root, 1, time.time())
    events = open(os.path.join(sd, "journal.jsonl")).read().splitlines()
    first = json.loads(events[0])
    first["host"] = "render-node-that-is-not-this-one"
    with open(os.path.join(sd, "journal.jsonl"), "w") as fh:
        fh.write("\n".join([json.dumps(first)] + events[1:]) + "\n")
    st = job_status(root)
    assert st.driver == "unknown" and st.alive is None
    assert st.counts["running"] == 1 and st.eta == pytest.approx(1.0)


def test_a_reused_pid_is_not_the_driver(tmp_path):
    root = str(tmp_path / "out")
    # This process started long after a run event a year old: its pid cannot be that run's driver.
    _live_journal(root, os.getpid(), time.time() - 365 * 86400)
    assert job_status(root).driver == "stopped"


def test_interrupted_then_resumed(tmp_path):
    root, t0 = str(tmp_path / "out"), time.time() - 100
    sd = _live_journal(root, os.getpid(), t0)
    j = Journal(sd)
    j.append(Failed(t0 + 5, "render.0002.main", 2, "RenderError: boom", None, None, True, True))
    j.append(RunEnded(t0 + 6, True, 3, 1))
    j.close()
    st = job_status(root)
    assert st.driver == "interrupted" and st.elapsed == pytest.approx(6.0)
    assert st.counts["failed"] == 1 and st.failures[0].attempts == 2 and st.failures[0].error == "RenderError: boom"
    # A new run resubmits the failed task: it is running again, not failed.
    j = Journal(sd)
    now = time.time()  # after this process started, or its pid could not be this run's driver
    j.append(RunStarted(now, "tiny", "tiny", 5, 2, os.getpid(), None))
    j.append(Submitted(now, "render.0002.main", 1))
    j.close()
    st = job_status(root)
    assert st.driver == "running" and len(st.runs) == 2
    assert st.counts == {"done": 3, "failed": 0, "running": 1, "pending": 1, "blocked": 0}


def test_no_job_here(tmp_path):
    with pytest.raises(NoJobError, match="no farm journal"):
        job_status(str(tmp_path))


# -- thumbnails against hand-computed values ----------------------------------------------------------
def test_thumbnail_averages_in_linear_light_and_clamps(tmp_path):
    px = np.zeros((4, 8, 3), np.float32)
    px[0, 1] = px[1, 0] = 1.0  # top-left 2×2 block: two black, two white, mean 0.5
    px[:2, 2:4] = 4.0  # over-exposed: clamps to 1
    px[2:, :2] = np.nan  # not a number: black
    path = str(tmp_path / "a.exr")
    write_image(path, px)
    th = thumbnail(path, size=4)  # 8 wide → 2×2 blocks
    assert th.shape == (2, 4, 3)
    assert th[0, 0] == pytest.approx([0.7353569] * 3, abs=1e-6)  # sRGB of 0.5
    assert th[0, 1] == pytest.approx([1.0] * 3)
    assert th[1, 0] == pytest.approx([0.0] * 3)
    # An 8-bit PNG is sRGB-encoded: black and white average to linear 0.5, not to code 128.
    png = str(tmp_path / "b.png")
    write_image(png, np.array([[0, 255]], np.uint8)[..., None].repeat(3, axis=2))
    assert thumbnail(png, size=1)[0, 0] == pytest.approx([0.7353569] * 3, abs=1e-6)
    # Grey (one channel) becomes grey RGB; odd sizes are padded by the edge.
    grey = str(tmp_path / "c.exr")
    write_image(grey, np.full((3, 5), 0.5, np.float32))
    assert thumbnail(grey, size=3).shape == (2, 3, 3)  # 2×2 blocks over 5×3 padded to 6×4
    assert np.allclose(thumbnail(grey, size=3), 0.7353569, atol=1e-6)


# -- the report --------------------------------------------------------------------------------------
class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.rects, self.titles, self.pre, self.external = [], [], 0, [], []
        self._in_svg = self._in_rect = self._in_pre = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if key in a and not a[key].startswith(("data:", "#")) and "://" in a[key]:
                self.external.append(a[key])
        if tag == "img" and "thumb" in a.get("class", ""):
            self.imgs.append(a)
        elif tag == "svg":
            self._in_svg = True
        elif tag == "rect" and self._in_svg:
            self.rects.append(a)
            self._in_rect = True
        elif tag == "title" and self._in_rect:
            self.titles += 1
        elif tag == "pre":
            self._in_pre = True
            self.pre.append("")

    def handle_endtag(self, tag):
        if tag == "svg":
            self._in_svg = False
        elif tag == "rect":
            self._in_rect = False
        elif tag == "pre":
            self._in_pre = False

    def handle_data(self, data):
        if self._in_pre:
            self.pre[-1] += data


def _parse(path: str) -> _Page:
    page = _Page()
    with open(path, encoding="utf-8") as fh:
        page.feed(fh.read())
    return page


def test_report_of_a_real_job(job, tmp_path):
    spec, _, _ = job
    root = _copy(job, tmp_path)
    info = write_report(root)
    assert info.path == os.path.join(root, "report.html") and info.thumbnails == 4 and info.failures == 1
    assert not [n for n in os.listdir(root) if n.endswith(".tmp")]  # written atomically
    page = _parse(info.path)
    assert len(page.imgs) == 4 and page.external == []
    assert [i["alt"] for i in page.imgs] == ["frame 0", "frame 1", "frame 2", "frame 3"]
    # Each thumbnail is the frame itself (32×24 needs no downscale), clamped and sRGB-encoded, to 1/255.
    for f, img in enumerate(page.imgs):
        assert img["src"].startswith("data:image/png;base64,")
        png = tmp_path / f"t{f}.png"
        png.write_bytes(base64.b64decode(img["src"].split(",", 1)[1]))
        got = read_image(str(png)).pixels
        frame = read_image(os.path.join(root, f"tiny.{f:04d}.exr")).pixels[..., :3]
        assert got.shape == (24, 32, 3)
        assert np.abs(got - np.round(linear_to_srgb(np.clip(frame, 0, 1)) * 255) / 255).max() <= 1 / 255 + 1e-6
    st = job_status(root)
    assert len(page.rects) == len(st.executions) == 5 and page.titles == 5
    assert sorted(r["data-task"] for r in page.rects) == sorted(x.task for x in st.executions)
    log = open(st.failures[0].log).read()
    assert f"--- {BROKEN} failed on" in log
    assert any(log.strip() in p for p in page.pre)
    assert len(os.listdir(os.path.join(root, ".farm", "tiny", "thumbs"))) == 4


def test_report_shows_broken_frames_and_escapes_logs(job, tmp_path):
    root = _copy(job, tmp_path)
    os.unlink(os.path.join(root, "tiny.0001.exr"))
    with open(os.path.join(root, "tiny.0002.exr"), "r+b") as fh:
        fh.truncate(100)
    with open(os.path.join(root, "logs", "render.0003.main.log"), "w") as fh:
        fh.write("<script>alert('x')</script> & more\n")
    j = Journal(state_dir(root, "tiny"))
    j.append(Failed(time.time(), "render.0003.main", 3, "<b>bad</b>", "tcp://w:1",
                    os.path.join(root, "logs", "render.0003.main.log"), True, True))
    j.close()
    out = str(tmp_path / "elsewhere" / "r.html")
    info = write_report(root, out)
    assert info.path == out and info.thumbnails == 1 and info.failures == 2
    assert sorted(info.unreadable) == ["tiny.0001.exr", "tiny.0002.exr"]
    text = open(out, encoding="utf-8").read()
    assert "<script>" not in text and "<b>bad</b>" not in text
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; more" in text
    page = _parse(out)
    assert any("<script>alert('x')</script> & more" in p for p in page.pre)
    assert len(page.imgs) == 1 and "missing" in text


def test_report_with_linked_thumbnails(job, tmp_path):
    root = _copy(job, tmp_path)
    info = write_report(root, link=True, size=64)
    page = _parse(info.path)
    assert len(page.imgs) == 4
    for img in page.imgs:
        assert img["src"].startswith(".farm/tiny/thumbs/") and os.path.isfile(os.path.join(root, img["src"]))
        assert (img["width"], img["height"]) == ("64", "48")  # shown enlarged to the asked size


def test_report_without_a_writable_thumbnail_cache(job, tmp_path):
    root = _copy(job, tmp_path)
    shutil.rmtree(os.path.join(root, ".farm", "tiny", "thumbs"), ignore_errors=True)
    blocker = os.path.join(root, ".farm", "tiny", "thumbs")
    with open(blocker, "w") as fh:  # a file where the cache folder would go: it cannot be made
        fh.write("not a folder")
    info = write_report(root)
    assert info.thumbnails == 4 and len(_parse(info.path).imgs) == 4
    assert open(blocker).read() == "not a folder"


def test_cli_status_and_report(job, tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli

    root = _copy(job, tmp_path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (os.getcwd(), os.environ.get("PYTHONPATH")) if p)}
    run = subprocess.run([sys.executable, "-m", "farm.cli", "status", root, "--json"], capture_output=True, text=True,
                         env=env)
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["counts"]["done"] == 5 and data["frames_done_range"] == "0-3" and data["driver"] == "finished"
    assert data["failures"][0]["task"] == BROKEN and "tasks" not in data
    runner = CliRunner()
    run = runner.invoke(cli, ["status", root])
    assert run.exit_code == 0 and "5/6 done" in run.output
    assert len(json.loads(runner.invoke(cli, ["status", root, "--json", "--tasks"]).output)["tasks"]) == 6
    run = runner.invoke(cli, ["report", root, "-o", str(tmp_path / "r.html")])
    assert run.exit_code == 0 and "4 frames, 1 failure, 5 tasks on the timeline" in run.output
    assert (tmp_path / "r.html").stat().st_size > 1000
    empty = tmp_path / "empty"
    empty.mkdir()
    for cmd in ("status", "report"):
        run = runner.invoke(cli, [cmd, str(empty)])
        assert run.exit_code == 2 and "no farm journal" in run.output
        run = runner.invoke(cli, [cmd, str(tmp_path / "absent")])
        assert run.exit_code == 2 and "does not exist" in run.output


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium is not installed")
def test_report_in_headless_chromium(job, tmp_path):
    root = _copy(job, tmp_path)
    info = write_report(root)
    profile = tmp_path / "profile"
    base = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={profile}", "--window-size=1200,900"]
    url = "file://" + info.path
    shot = tmp_path / "shot.png"
    subprocess.run(base + [f"--screenshot={shot}", url], capture_output=True, timeout=120, check=True)
    image = read_image(str(shot)).pixels[..., :3]
    assert image.shape[:2] == (900, 1200)
    colours = np.unique(np.round(image * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200 and image.std() > 0.02  # text, tables and pictures, not a blank page
    dom = subprocess.run(base + ["--dump-dom", url], capture_output=True, text=True, timeout=120, check=True).stdout
    assert dom.count('<img class="thumb') == 4 and dom.count("<rect ") == 5 and BROKEN in dom


# -- a live job, watched from another process ----------------------------------------------------------
@pytest.mark.slow
def test_status_of_a_running_farm_run(tmp_path):
    spec = tmp_path / "live.yaml"
    spec.write_text(SPEC.replace("frames: 0-3", "frames: 0-23").replace("{frame: 3,", "{frame: 23,")
                    .replace("width: 32, height: 24", "width: 160, height: 120"))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (os.getcwd(), os.environ.get("PYTHONPATH")) if p)}
    proc = subprocess.Popen([sys.executable, "-m", "farm.cli", "run", str(spec), "--no-progress"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    root = str(tmp_path / "out")
    seen = None
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            try:
                st = job_status(root)
            except NoJobError:
                time.sleep(0.2)
                continue
            if st.driver == "running" and 0 < st.counts["done"] < st.total:
                seen = st
                break
            time.sleep(0.1)
        out, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert seen is not None and seen.alive and seen.pid == proc.pid and seen.eta is not None
    final = job_status(root)
    assert final.driver == "finished" and final.finished and final.frames_range == "0-23"


# -- one recorded journal: status, report and verify agree ---------------------------------------------
DATA = os.path.join(os.path.dirname(__file__), "data")


def _recorded_job(root: str, name: str = "tiny", journal: str = "journal_v2.jsonl", graph: bool = True) -> str:
    """An output directory holding the recorded journal (and its files) as job ``name``; returns the state dir."""
    from jobs.graph import Task

    sd = state_dir(root, name)
    os.makedirs(sd, exist_ok=True)
    shutil.copy(os.path.join(DATA, journal), os.path.join(sd, "journal.jsonl"))
    with open(os.path.join(DATA, "outputs.json")) as fh:
        for rel, text in json.load(fh).items():
            os.makedirs(os.path.dirname(os.path.join(root, rel)) or root, exist_ok=True)
            with open(os.path.join(root, rel), "w") as out:
                out.write(text)
    if graph:
        terrain = Task("terrain", "terrain", None, {}, outputs=("terrain/tiny.ter",), intermediate=True)
        renders = tuple(Task(f"render.000{f}.main", "render", f, {}, outputs=(f"tiny.000{f}.txt",), deps=("terrain",))
                        for f in (1, 2, 3))
        assemble = Task("assemble.0002", "assemble", 2, {}, outputs=("tiny.0002.pano.txt",), deps=("render.0002.main",))
        write_graph(TaskGraph((terrain,) + renders + (assemble,), name="tiny"), os.path.join(sd, GRAPH_NAME))
    return sd


def test_status_report_and_verify_agree_on_a_recorded_journal(tmp_path):
    from farm.state import fold
    from farm.verify import verify_job

    root = str(tmp_path / "out")
    _recorded_job(root)
    st = job_status(root)
    assert st.namespace == "tiny" and st.graph and st.total == 5 and st.driver == "finished" and len(st.runs) == 2
    assert st.counts == {"done": 3, "failed": 1, "running": 0, "pending": 0, "blocked": 1}
    assert st.by_kind["render"] == {"done": 2, "failed": 1, "running": 0, "pending": 0, "blocked": 0}
    assert st.frames == (1, 2, 3) and st.frames_done == (1, 3) and st.frames_failed == (2,)
    assert [(f.task, f.attempts, f.log) for f in st.failures] == [("render.0002.main", 3, None)]
    assert st.failed_attempts == 2 and st.lost_attempts == 1 and st.adopted == 1 and len(st.executions) == 4
    text = format_status(st)
    assert "lost     1 attempts lost with their workers" in text and "adopted  1 completions" in text
    assert "failed   render.0002.main (attempt 3): TaskInputError: /gone/t.ter: cannot read terrain" in text
    # verify: the final outputs of the done tasks check out; those of the failed and the blocked one do not.
    checked, findings = verify_job(root)
    assert checked == 4 and {f.task for f in findings} == {"render.0002.main", "assemble.0002"}
    final_done = {t.id for t in st.tasks if t.state == "done" and not t.intermediate}
    final = {t.id for t in st.tasks if not t.intermediate}
    assert final - {f.task for f in findings} == final_done == {"render.0001.main", "render.0003.main"}
    # report: the same failures and the same executions on its timeline.
    info = write_report(root)
    assert info.failures == len(st.failures) == 1 and info.bars == len(st.executions) == 4
    assert len(_parse(info.path).rects) == 4
    # and the fold itself, which all three read through.
    counts = fold(Journal(state_dir(root, "tiny")).events()).counts()
    assert (counts["done"], counts["failed"], counts["blocked"]) == (3, 1, 1)
    # A changed output is caught by verify's checksum, and status still reads the journal's word.
    with open(os.path.join(root, "tiny.0003.txt"), "w") as fh:
        fh.write("frame X\n")
    assert [f.problem for f in verify_job(root)[1] if f.task == "render.0003.main"] == [
        "differs from what was written (size or checksum changed)"]


def test_a_legacy_journal_without_a_graph_still_reads(tmp_path):
    from farm.verify import verify_job

    root = str(tmp_path / "out")
    os.makedirs(os.path.join(root, ".farm"))
    _recorded_job(root, name="", journal="journal_v1.jsonl", graph=False)
    st = job_status(root)
    assert st.namespace == "" and not st.graph and st.driver == "finished"
    assert st.counts == {"done": 3, "failed": 0, "running": 0, "pending": 0, "blocked": 0} and st.total == 3
    assert st.failed_attempts == 1 and any("cut short by a crash" in w for w in st.warnings)
    assert verify_job(root) == (3, [])  # the journaled outputs, checked against their checksums
    os.unlink(os.path.join(root, "tiny.0001.txt"))
    [finding] = verify_job(root)[1]
    assert (finding.task, finding.path, finding.problem) == ("render.0001.main", "tiny.0001.txt", "missing")


def test_several_jobs_in_one_folder(tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli
    from farm.status import AmbiguousJobError

    root = str(tmp_path / "out")
    _recorded_job(root, "flight")
    _recorded_job(root, "stitch-0a1b2c3d", journal="journal_v1.jsonl", graph=False)
    with pytest.raises(AmbiguousJobError, match=r"holds 2 jobs \(flight, stitch-0a1b2c3d\); name one with --job"):
        job_status(root)
    assert job_status(root, job="flight").total == 5 and job_status(root, job="stitch-0a1b2c3d").total == 3
    runner = CliRunner()
    for cmd in (["status"], ["report"], ["verify"]):
        run = runner.invoke(cli, cmd + [root])
        assert run.exit_code == 2 and "holds 2 jobs (flight, stitch-0a1b2c3d); name one with --job NAME" in run.output
        run = runner.invoke(cli, cmd + [root, "--job", "nope"])
        assert run.exit_code == 2 and "no job 'nope' here" in run.output and "jobs here: flight, stitch-0a1b2c3d" in run.output
    run = runner.invoke(cli, ["status", root, "--job", "flight"])
    assert run.exit_code == 0 and "3/5 done, 1 failed" in run.output and "(.farm/flight)" in run.output
    run = runner.invoke(cli, ["verify", root, "--job", "stitch-0a1b2c3d"])
    assert run.exit_code == 0 and "all 3 outputs verify" in run.output


def test_cli_status_task_prints_its_story(tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli

    root = str(tmp_path / "out")
    _recorded_job(root)
    runner = CliRunner()
    run = runner.invoke(cli, ["status", root, "--task", "render.0003.main"])
    assert run.exit_code == 0, run.output
    lines = run.output.splitlines()
    assert lines[0] == "task render.0003.main (render, frame 3)  done, 2 attempts, 1 completion"
    body = "\n".join(lines[1:])
    assert "submit    pending → running" in body and "attempt 1" in body
    assert "lost      running → lost" in body and "on tcp://10.0.0.2:4000, the worker holding it died" in body
    assert "adopted   pending → done" in body and "adopted: 1 output(s)" in body
    assert [line.split()[4] for line in lines[1:]] == ["run", "submit", "lost", "submit", "submit", "end", "adopted",
                                                       "run", "end"]
    data = json.loads(runner.invoke(cli, ["status", root, "--task", "render.0002.main", "--json"]).output)
    assert [s["event"] for s in data["story"]].count("failed") == 3  # two failures, one a retry (two moves)
    assert data["story"][2]["detail"] == "RenderError: boom" and data["namespace"] == "tiny"
    run = runner.invoke(cli, ["status", root, "--task", "render.0004.main"])
    assert run.exit_code == 2 and "no task 'render.0004.main' in this job; did you mean" in run.output
    assert "Traceback" not in run.output


def test_a_planned_job_not_started_yet(tmp_path):
    root = str(tmp_path / "out")
    sd = _recorded_job(root)
    os.unlink(os.path.join(sd, "journal.jsonl"))  # the graph is written; the driver has journaled nothing yet
    st = job_status(root)
    assert st.driver == "not started" and st.total == 5 and st.counts["pending"] == 5 and st.runs == ()
    assert "0/5 done" in format_status(st)


def test_a_damaged_journal_is_named_not_a_traceback(tmp_path):
    from click.testing import CliRunner

    from farm.cli import cli

    root = str(tmp_path / "out")
    sd = _recorded_job(root)
    path = os.path.join(sd, "journal.jsonl")
    lines = open(path).read().splitlines(keepends=True)
    lines[2] = '{"v": 2, "event": "done", "time": 1003.0, "task": "terrain", "attempt": "first"}\n'
    with open(path, "w") as fh:
        fh.writelines(lines)
    for cmd in ("status", "report", "verify"):
        run = CliRunner().invoke(cli, [cmd, root])
        assert run.exit_code == 2, (cmd, run.output)
        assert f"{path}:3: done.attempt: bad value 'first'" in run.output and "Traceback" not in run.output


def test_status_lists_task_kinds_in_the_order_a_job_makes_them():
    from farm.status import _kind_order

    kinds = ["deliver", "qc", "render", "encode", "terrain", "assemble", "probe"]
    assert sorted(kinds, key=_kind_order) == ["terrain", "render", "assemble", "qc", "encode", "deliver", "probe"]


def test_the_report_counts_frames_not_the_delivered_sequence_that_copies_them():
    from types import SimpleNamespace as NS

    from farm.report import _final_outputs

    def task(id, kind, frame, paths):
        return NS(id=id, kind=kind, frame=frame, state="done", intermediate=False, outputs=[NS(path=p) for p in paths])

    st = NS(tasks=[task("render.0000.main", "render", 0, ["f.0000.png"]), task("render.0001.main", "render", 1, ["f.0001.png"]),
                   task("deliver.show", "deliver", None, ["deliver/show/show.0000.png", "deliver/show/show.0001.png"])])
    assert _final_outputs(st) == [(0, "f.0000.png"), (1, "f.0001.png")]
