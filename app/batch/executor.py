"""Where batch tasks run: in this process, or as tasks on Dask distributed.

- ``workers=1``: in process, one after another (no Dask imported).
- ``workers=N`` (default: one per core): a local Dask cluster of N worker processes with one
  thread each; each gets ``LP_NUM_THREADS`` = its share of the cores, so llvmpipe's threads do
  not fight over them, and opens its EGL context once (app/batch/render.py keeps it).
- ``scheduler=ADDRESS``: an existing Dask cluster (``tcp://host:8786``); its workers need this
  project importable and the scenes at the same paths (docs/regress.md).

Results come back to the client as they finish, with a progress bar (an estimate of the time
left) on stderr. Ctrl-C cancels what is left and closes the cluster.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from app import ROOT

CLUSTER_START_S = 120  # seconds to wait for a local cluster's workers


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class TaskFailed(RuntimeError):
    """A task that did not come back from the cluster (its worker died, or its result could
    not travel); the CLI reports it in one line."""


class Executor:
    """Run ``fn`` over items; :meth:`map` yields results in completion order."""

    description = "in process"
    workers = 1

    def map(
        self, fn: Callable, items: Sequence, label: str, progress=None, weight=None
    ) -> Iterator[Any]:
        """``fn(item)`` for each item, yielded as each finishes; the bar counts
        ``weight(item)`` per item (default 1)."""
        from app.analysis.sweep import progress_bar

        weight = weight or (lambda _item: 1)
        bar = progress_bar(sum(weight(i) for i in items), label, enabled=progress, unit="render")
        try:
            for item in items:
                result = fn(item)
                bar.update(weight(item))
                yield result
        finally:
            bar.close()

    def run_everywhere(self, fn: Callable) -> list:
        """``fn()`` once on each worker (here: once)."""
        return [fn()]

    def close(self) -> None:
        pass


class DaskExecutor(Executor):
    def __init__(self, client, cluster=None, description: str = ""):
        self.client = client
        self.cluster = cluster
        self.description = description
        self.workers = len(client.scheduler_info().get("workers", {})) or 1

    def map(
        self, fn: Callable, items: Sequence, label: str, progress=None, weight=None
    ) -> Iterator[Any]:
        from distributed import as_completed

        from app.analysis.sweep import progress_bar

        weight = weight or (lambda _item: 1)
        bar = progress_bar(sum(weight(i) for i in items), label, enabled=progress, unit="render")
        futures = [self.client.submit(fn, item, pure=False) for item in items]
        sizes = {f.key: weight(i) for f, i in zip(futures, items, strict=True)}
        try:
            for fut in as_completed(futures):
                try:
                    result = fut.result()
                except Exception as exc:  # a worker died, or a result did not travel
                    lines = str(exc).strip().splitlines()
                    raise TaskFailed(
                        f"{label}: a task failed on {self.description} "
                        f"({type(exc).__name__}: {lines[-1] if lines else ''})"
                    ) from None
                bar.update(sizes[fut.key])
                yield result
        finally:
            bar.close()
            left = [f for f in futures if not f.done()]
            if left:
                self.client.cancel(left)

    def run_everywhere(self, fn: Callable) -> list:
        # A task pinned to each worker (not client.run: that runs beside the worker's task
        # thread, and the work it sets up belongs on that thread).
        addresses = list(self.client.scheduler_info()["workers"])
        futs = [
            self.client.submit(fn, workers=[a], allow_other_workers=False, pure=False)
            for a in addresses
        ]
        return self.client.gather(futs)

    def close(self) -> None:
        try:
            self.client.close(timeout=10)
        finally:
            if self.cluster is not None:
                self.cluster.close(timeout=10)


def _worker_env(share: int) -> dict[str, str]:
    path = os.environ.get("PYTHONPATH", "")
    parts = [str(ROOT), *(p for p in path.split(os.pathsep) if p and p != str(ROOT))]
    return {
        "LP_NUM_THREADS": str(share),
        "PYTHONPATH": os.pathsep.join(parts),  # the workers import this checkout's app
        # Embree, numpy's BLAS and TBB take the same share.
        "OMP_NUM_THREADS": str(share),
        "OPENBLAS_NUM_THREADS": str(share),
        **{k: v for k, v in os.environ.items() if k.startswith("AOSTUDIO_")},
    }


def open_executor(workers: int | None = None, scheduler: str | None = None, say=print) -> Executor:
    """The executor for ``--workers`` / ``--scheduler`` (see the module's doc)."""
    if scheduler is None and workers == 1:
        return Executor()
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValueError(
            "Dask distributed is not installed: pip install 'distributed', or run with --workers 1"
        ) from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise ValueError(
                f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc}); start "
                "one with `dask scheduler` and workers with `dask worker ADDRESS --nthreads 1`"
            ) from None
        ex = DaskExecutor(client, description=f"Dask cluster at {scheduler}")
        return ex
    n = workers or cores()
    share = max(1, cores() // n)
    import dask

    try:
        # Not the workers' statistical profiler: it samples every thread's stack every 10 ms
        # for a dashboard this cluster does not serve, on the cores the renders need.
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
                env=_worker_env(share),
                timeout=CLUSTER_START_S,
            )
    except BaseException:  # Ctrl-C while the workers start: stop them here, quietly
        _close_half_started()
        raise
    try:
        client = Client(cluster)
    except BaseException:
        cluster.close()
        raise
    return DaskExecutor(
        client, cluster, f"local Dask cluster: {n} worker processes × LP_NUM_THREADS={share}"
    )


def _close_half_started() -> None:
    """Close the clusters whose start was cut short (distributed would try at exit and print
    a traceback about a worker still starting)."""
    from distributed.deploy.spec import SpecCluster

    for cluster in list(SpecCluster._instances):
        try:
            cluster.close(timeout=5)
        except BaseException:  # noqa: BLE001 (half started: whatever it says, it is going)
            pass
        SpecCluster._instances.discard(cluster)


@contextmanager
def executor(workers: int | None = None, scheduler: str | None = None, say=print):
    ex = open_executor(workers, scheduler, say)
    try:
        yield ex
    finally:
        ex.close()
