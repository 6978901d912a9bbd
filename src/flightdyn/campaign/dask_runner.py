"""Run campaign chunks on Dask: a ``LocalCluster`` on this machine, or an existing cluster
given by its scheduler address (``--scheduler tcp://HOST:PORT``).

Each chunk is one task, ``run_chunk(campaign, start, stop)`` with the serial batch kernel
(parallelism comes from the workers; the kernel releases the GIL, so threaded workers run
concurrently too).  Results come back to this process, which alone writes the chunk files:
a worker needs no access to the output directory, and a chunk is written once, when its
result arrives.  When a worker dies, the scheduler reruns its unfinished tasks elsewhere,
and since a chunk's result depends only on (seed, campaign, sample range), the rerun gives
the same numbers: no sample is lost or duplicated.

Numba kernels are compiled in this process before any task is sent, into the on-disk
kernel cache, so workers on this machine load machine code instead of compiling it.  Workers
elsewhere share that cache when ``FLIGHTDYN_CACHE_DIR`` points to a shared directory;
otherwise each compiles once, on its first task.
"""

from __future__ import annotations

from collections.abc import Iterator

from ..errors import FlightdynError, InputError
from .runner import Campaign, CampaignError, ChunkResult, run_chunk

TASK_PREFIX = "flightdyn-chunk"


def chunk_task(campaign: Campaign, start: int, stop: int) -> ChunkResult:
    """The Dask task: one chunk on the worker's thread (serial kernel)."""
    return run_chunk(campaign, start, stop, parallel=False)


def warm_kernels(campaign: Campaign) -> None:
    """Compile (or load) the batch kernels for this campaign's aero model in this process."""
    run_chunk(campaign, 0, 1, parallel=False)


class DaskExecutor:
    """Chunks as Dask tasks.  Use as a context manager::

        with DaskExecutor(workers=4) as ex:               # LocalCluster, 4 processes
            run_campaign(campaign, n, out, executor=ex)
        with DaskExecutor(scheduler="tcp://10.0.0.5:8786") as ex:  # an existing cluster
            ...

    ``workers`` processes of ``threads_per_worker`` threads for a LocalCluster (loopback
    only, no dashboard); ``scheduler`` connects to a running cluster instead.
    """

    def __init__(self, *, scheduler: str | None = None, workers: int | None = None,
                 threads_per_worker: int = 1, timeout: float = 30.0):
        if scheduler is not None and workers is not None:
            raise InputError("give --scheduler (an existing cluster) or --workers (a local "
                             "cluster), not both")
        if workers is not None and workers < 1:
            raise InputError(f"--workers must be a positive integer, got {workers}")
        self.scheduler, self.workers = scheduler, workers
        self.threads_per_worker, self.timeout = threads_per_worker, timeout
        self.client = None
        self.cluster = None

    def __enter__(self) -> "DaskExecutor":
        from distributed import Client, LocalCluster
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=self.timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise FlightdynError(f"--scheduler {self.scheduler}: cannot connect to a Dask "
                                     f"scheduler there ({exc})") from None
        else:
            self.cluster = LocalCluster(n_workers=self.workers or 1,
                                        threads_per_worker=self.threads_per_worker,
                                        processes=True, host="127.0.0.1",
                                        dashboard_address=None)
            self.client = Client(self.cluster)
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> process id."""
        import os
        return self.client.run(os.getpid)

    def run(self, campaign: Campaign, ranges) -> Iterator[ChunkResult]:
        """Submit every chunk, yield results as they finish (any order)."""
        from distributed import as_completed
        from distributed.client import FutureCancelledError
        try:
            from distributed import KilledWorker
        except ImportError:                       # older layouts
            from distributed.scheduler import KilledWorker
        ranges = list(ranges)
        if not ranges:
            return
        if self.client is None:
            raise RuntimeError("use DaskExecutor as a context manager")
        warm_kernels(campaign)
        tag = campaign.spec_hash()[:8] + campaign.aircraft_hash()[:4] + f"{campaign.seed:x}"
        futures = [self.client.submit(chunk_task, campaign, a, b, pure=False,
                                      key=f"{TASK_PREFIX}-{tag}-{a}-{b}") for a, b in ranges]
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except (KilledWorker, FutureCancelledError) as exc:
                    raise CampaignError(
                        f"a chunk could not be computed: its workers kept dying ({exc}); the "
                        "finished chunks are saved, rerun the same command to resume") from None
                future.release()
                yield result
        finally:
            for f in futures:
                f.cancel()
