"""Cluster set-up: an existing scheduler by address, and the batch script dask-jobqueue would submit."""
import pytest
from distributed import LocalCluster

from farm import execute
from farm.cluster import make_jobqueue_cluster
from jobs.graph import Task, TaskGraph
from jobs.spec import ClusterSection, JobqueueSection


def test_existing_scheduler_by_address(tmp_path):
    graph = TaskGraph((Task("p", "probe", 0, {}, outputs=("p.txt",)),))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        result = execute(graph, str(tmp_path), scheduler=lc.scheduler_address, progress=False)
    assert result.ok and (tmp_path / "p.txt").exists()


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    from farm.errors import ClusterError

    graph = TaskGraph((Task("p", "probe", 0, {}, outputs=("p.txt",)),))
    with pytest.raises(ClusterError, match="cannot reach the dask scheduler at tcp://127.0.0.1:9"):
        execute(graph, str(tmp_path), ClusterSection(address="tcp://127.0.0.1:9"), progress=False)


def test_slurm_job_script():
    pytest.importorskip("dask_jobqueue")
    cluster = make_jobqueue_cluster(JobqueueSection(system="slurm", cores=4, memory="8GiB", queue="render",
                                                    walltime="02:00:00", account="dome"))
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    assert "#SBATCH -p render" in script and "#SBATCH -t 02:00:00" in script and "#SBATCH -A dome" in script
    assert "--nthreads 4" in script and "--memory-limit 8.00GiB" in script and "#SBATCH --mem=8G" in script


def test_local_workers_share_the_cores_without_upsetting_numba():
    """numba refuses to compile when NUMBA_NUM_THREADS changes after import; the farm never sets it,
    and limits each task's numba threads to its share of the cores instead."""
    import os

    from farm.cluster import open_client
    from farm.worker import limit_threads

    def probe():
        import numba
        from numba.core import config

        share = limit_threads()
        config.reload_config()  # what every new compile does
        return share, numba.get_num_threads()

    before = dict(os.environ)
    with open_client(None, workers=2) as client:
        got = client.gather(client.map(lambda i: probe(), range(4), pure=False))
    share = max(1, (os.cpu_count() or 1) // 2)
    assert set(got) == {(share, share)}
    from numba.core import config

    config.reload_config()  # and this process's environment is untouched
    assert os.environ.get("NUMBA_NUM_THREADS") == before.get("NUMBA_NUM_THREADS")


def test_two_jobs_on_one_scheduler_share_it(tmp_path):
    """The driver's window keeps a job from queueing all its tasks at once: a second job sent to the
    same scheduler gets its first results at once instead of after the first job's backlog."""
    import threading
    import time

    from farm.cluster import open_client
    from farm.journal import Journal
    from farm.layout import state_dir

    def probes(name, n):
        return TaskGraph(tuple(Task(f"p.{i:02d}", "probe", i, {"seconds": 0.1}, outputs=(f"{name}/{i:02d}.txt",))
                               for i in range(n)), name=name)

    with open_client(None, workers=2) as client:
        address = client.scheduler.address
        first = threading.Thread(target=execute, args=(probes("first", 60), str(tmp_path)),
                                 kwargs=dict(scheduler=address, progress=False))
        first.start()
        time.sleep(0.8)
        started = time.time()
        assert execute(probes("second", 20), str(tmp_path), scheduler=address, progress=False).ok
        first.join()
    done = {name: sorted(e.time for e in Journal(state_dir(str(tmp_path), name)).events() if e.name == "done")
            for name in ("first", "second")}
    assert done["second"][0] - started < 1.5  # not after the first job's backlog (60 × 0.1 s on 2 workers)
    assert done["second"][0] < done["first"][-1] - 0.5  # interleaved, not first-come-first-served


def test_no_dashboard_link_without_bokeh(capsys):
    import importlib.util

    from farm.cluster import open_client
    from farm.executor import _Progress

    if importlib.util.find_spec("bokeh") is not None:
        pytest.skip("bokeh is installed here: the dashboard exists")
    with open_client(None, workers=1) as client:
        bar = _Progress(1, enabled=True)
        bar.dashboard(client)
        bar.close()
    assert "dashboard" not in capsys.readouterr().out


def test_stitch_namespaces_differ_by_what_they_stitch():
    from farm.layout import stitch_namespace, valid_namespace

    def stitch(out):
        return TaskGraph((Task("assemble.0000", "assemble", 0, {}, inputs=("/r/f.exr",), outputs=(out,)),),
                         name="stitch-fisheye")

    a, b = stitch_namespace(stitch("dome.0000.exr")), stitch_namespace(stitch("pano.0000.exr"))
    assert a != b and a == stitch_namespace(stitch("dome.0000.exr"))
    assert valid_namespace(a) and a.startswith("stitch-") and len(a) == len("stitch-") + 8
