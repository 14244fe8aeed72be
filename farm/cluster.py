"""Getting a dask client: a LocalCluster (default), an existing scheduler, or dask-jobqueue."""
from __future__ import annotations

import contextlib
import logging
import os

import dask
from typing import Iterator

from jobs.spec import ClusterSection, JobqueueSection, LocalClusterSection

from .errors import ClusterError

__all__ = ["open_client", "local_worker_count", "make_jobqueue_cluster", "THREADS_ENV"]

#: How many threads a local worker's numba kernels may use (set by the farm for its LocalCluster).
THREADS_ENV = "TGS_FARM_THREADS"


def local_worker_count(section: LocalClusterSection | None) -> int:
    if section is not None and section.workers:
        return section.workers
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


@contextlib.contextmanager
def open_client(cluster: ClusterSection | None = None, *, scheduler: str | None = None,
                workers: int | None = None, threads: int | None = None, quiet: bool = True) -> Iterator:
    """A connected ``distributed.Client``; a cluster it started is closed on exit."""
    from distributed import Client

    cluster = cluster or ClusterSection()
    address = scheduler or cluster.address
    if address:
        security = None
        if cluster.tls_ca or address.startswith("tls://"):
            from distributed.security import Security

            security = Security(tls_ca_file=cluster.tls_ca, tls_client_cert=cluster.tls_cert,
                                tls_client_key=cluster.tls_key, require_encryption=True)
        try:
            client = Client(address, security=security, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"cannot reach the dask scheduler at {address}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    if cluster.jobqueue is not None:
        with _jobqueue_client(cluster, workers) as client:
            yield client
        return
    yield from _local(cluster.local, workers, threads, quiet)


def _local(section: LocalClusterSection | None, workers: int | None, threads: int | None, quiet: bool):
    from distributed import Client, LocalCluster

    n = workers or local_worker_count(section)
    t = threads or (section.threads if section else 1)
    cores = os.cpu_count() or 1
    # Each worker runs numba-parallel kernels; share the cores instead of oversubscribing them.
    # Not through NUMBA_NUM_THREADS: numba reads it at import and refuses to compile once the
    # environment disagrees, and distributed's pre-spawn environment would also change this
    # process's. The worker applies the limit per task with numba.set_num_threads (farm.worker).
    per_worker = str(max(1, cores // max(1, n * t)))
    env = {THREADS_ENV: per_worker, "OMP_NUM_THREADS": per_worker, "OPENBLAS_NUM_THREADS": per_worker}
    # dask serves HTTP (health, metrics; the dashboard with bokeh) in any case: on a free port, not 8787.
    dashboard = ":0"
    # farm.worker's dask_setup: the workers leave Ctrl-C to the driver, which drains (lets running tasks finish).
    kwargs = dict(n_workers=n, threads_per_worker=t, processes=True, dashboard_address=dashboard,
                  env=env, silence_logs=logging.CRITICAL if quiet else logging.WARNING, preload=["farm.worker"])
    if section is not None and section.memory_limit:
        kwargs["memory_limit"] = section.memory_limit
    try:
        # A task whose worker dies comes back to the driver at once and dask never runs it again
        # behind the driver's back: the farm's retry policy is the only one (it counts the attempt
        # only if the task had started). The driver's window bounds what is submitted, so the scheduler
        # need not hold tasks back (its queuing would cost a round trip before each next task).
        with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                              "distributed.scheduler.worker-saturation": "inf"}):
            lc = LocalCluster(**kwargs)
    except Exception as exc:  # dask raises many kinds here; the user needs the message
        raise ClusterError(f"cannot start a local dask cluster: {exc}") from None
    client = Client(lc)
    try:
        yield client
    finally:
        _close_local(client, lc, quiet)


def _close_local(client, lc, quiet: bool = True) -> None:
    """Close a local cluster within a few seconds, even with tasks still running (after an interrupt,
    once the driver has waited what it waits for them): their workers are ended first, without restarts."""
    import psutil

    procs = []
    for nanny in list(getattr(lc, "workers", {}).values()):
        if hasattr(nanny, "auto_restart"):
            nanny.auto_restart = False
        pid = getattr(getattr(nanny, "process", None), "pid", None)
        if pid:
            try:
                procs.append(psutil.Process(pid))
            except psutil.Error:
                pass
    if quiet:  # the scheduler logs its comms to the ended workers closing, with tracebacks: not news
        for name in list(logging.root.manager.loggerDict):
            if name == "distributed" or name.startswith("distributed."):
                logging.getLogger(name).setLevel(logging.CRITICAL)
    # Workers of an interrupted run may still be in a task (compiled code does not stop on request):
    # a polite close would wait for them, and distributed would wait again at exit. The farm owns
    # these processes and every finished task is already committed, so they are ended first.
    for p in procs:
        try:
            p.kill()
        except psutil.Error:
            pass
    for step in (lambda: client.close(timeout=2), lambda: lc.close(timeout=3)):
        try:
            step()
        except Exception:  # closing anyway
            pass


def make_jobqueue_cluster(spec: JobqueueSection):
    """The dask-jobqueue cluster object for ``cluster.jobqueue`` (nothing is submitted until it scales).

    ``make_jobqueue_cluster(spec).job_script()`` shows the batch script each worker job will run.
    """
    try:
        import dask_jobqueue
    except ImportError:
        raise ClusterError("cluster.jobqueue needs dask-jobqueue: pip install 'tgs-farm[jobqueue]'") from None
    cls = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster, "sge": dask_jobqueue.SGECluster}[spec.system]
    kwargs = dict(cores=spec.cores, memory=spec.memory, processes=1, **spec.options)
    for key in ("queue", "walltime", "account"):
        if getattr(spec, key):
            kwargs[key] = getattr(spec, key)
    try:
        return cls(**kwargs)
    except Exception as exc:  # dask-jobqueue raises many kinds; the user needs the message
        raise ClusterError(f"cannot set up the {spec.system} cluster: {exc}") from None


@contextlib.contextmanager
def _jobqueue_client(cluster: ClusterSection, workers: int | None):
    from distributed import Client

    hpc = make_jobqueue_cluster(cluster.jobqueue)
    hpc.scale(jobs=workers or cluster.jobqueue.jobs)
    client = Client(hpc)
    try:
        yield client
    finally:
        client.close()
        hpc.close()
