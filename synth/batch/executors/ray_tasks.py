"""The `ray` executor: one Ray task per scene, on an existing cluster or a local one.

Each task declares `num_cpus=1` (a scene renders in one process) and `max_retries`, so
Ray runs a scene again when its worker dies (`generate` resumes it from the frames already
written); an error the scene itself raises comes back in its outcome and is not retried.
With `address` the run joins that cluster (`ray://host:10001`, or `auto`) and only
disconnects afterwards; without it, it starts a local instance of `workers` CPUs for the
run and shuts it down after. The workers of a remote cluster need this package installed.
"""

from __future__ import annotations

import time

from s3dsg.errors import InputError
from synth.batch.executors.base import OnDone, SceneJob, run_scene


def import_ray():
    """The `ray` module, or InputError naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise InputError("--executor ray needs Ray: pip install .[ray]") from None
    return ray


class RayExecutor:
    """One task per scene; at most `workers` at once on a local instance."""

    name = "ray"

    def __init__(self, workers: int, retries: int = 3, address: str | None = None) -> None:
        if workers < 1:
            raise InputError("--workers must be at least 1")
        self.ray = import_ray()
        self.workers = workers
        self.retries = retries
        self.address = address

    def run(self, jobs: list[SceneJob], on_done: OnDone) -> dict[str, float]:
        import logging

        ray = self.ray
        start = time.perf_counter()
        # A caller (a test, a notebook) that already holds a Ray session keeps it.
        owned = not ray.is_initialized()
        if owned:
            try:
                if self.address:
                    ray.init(address=self.address, logging_level=logging.WARNING)
                else:
                    ray.init(num_cpus=self.workers, include_dashboard=False, logging_level=logging.WARNING)
            except ConnectionError as exc:
                raise InputError(f"cannot reach the Ray cluster at {self.address}: {exc}") from None
        timings = {"ray_init_s": time.perf_counter() - start}
        try:
            task = ray.remote(num_cpus=1, max_retries=self.retries)(run_scene)
            refs = {task.remote(job): job for job in jobs}
            pending = list(refs)
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # e.g. its worker died more than `retries` times
                        raise RuntimeError(f"{refs[ref].name}: {type(exc).__name__}: {exc}") from None
                    on_done(outcome)
        finally:
            if owned:
                stop = time.perf_counter()
                ray.shutdown()
                timings["ray_shutdown_s"] = time.perf_counter() - stop
        return timings
