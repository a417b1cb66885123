"""The `local` executor: a process pool on this machine.

Spawned processes (not forked): pyrender's EGL context, the process's one OffscreenRenderer
and torch's threads do not survive a fork. A worker that dies (killed, out of memory) breaks
the whole pool, and CPython ends the pool's other workers too; the unfinished scenes then go
to a fresh pool, where `generate` resumes each from the frames already written, up to
`retries` times.

Like Ray, which starts its workers with `OMP_NUM_THREADS` set to a task's CPUs, the pool's
processes start with one OpenMP/BLAS thread each (unless the caller set the variable), so
`workers` scenes do not each start a thread per core and both executors run a scene under
the same thread settings (timings in docs/synth.md).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from contextlib import contextmanager

from s3dsg.errors import InputError
from synth.batch.executors.base import OnDone, SceneJob, run_scene

THREADS_PER_WORKER = 1
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def worker_threads(threads: int) -> Iterator[None]:
    """Thread-count variables for processes started inside, where the caller has not set them."""
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = str(threads)
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


class LocalExecutor:
    """Up to `workers` scenes at once, each in its own spawned process."""

    name = "local"

    def __init__(self, workers: int, retries: int = 3, address: str | None = None) -> None:
        if address:
            raise InputError("--ray-address applies to --executor ray only")
        if workers < 1:
            raise InputError("--workers must be at least 1")
        self.workers = workers
        self.retries = retries
        self.restarts = 0  # pools replaced after a worker died

    def run(self, jobs: list[SceneJob], on_done: OnDone) -> dict[str, float]:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool

        todo = {job.index: job for job in jobs}
        context = mp.get_context("spawn")
        timings = {"pool_start_s": 0.0}
        while todo:
            start = time.perf_counter()
            broken = False
            with ProcessPoolExecutor(min(self.workers, len(todo)), mp_context=context) as pool:
                with worker_threads(THREADS_PER_WORKER):  # spawned on submit: they inherit the variables
                    futures = {pool.submit(run_scene, job): job for job in todo.values()}
                timings["pool_start_s"] += time.perf_counter() - start
                for future in as_completed(futures):
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    del todo[futures[future].index]
                    on_done(outcome)
            if broken:
                self.restarts += 1
                if self.restarts > self.retries:
                    names = ", ".join(job.name for job in todo.values())
                    raise RuntimeError(f"worker processes died {self.restarts} times; unfinished: {names}")
        timings["pool_restarts"] = float(self.restarts)
        return timings
