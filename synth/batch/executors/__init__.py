"""Where a batch's scenes run: executors by name, behind one interface (`base.Executor`)."""

from __future__ import annotations

from synth.batch.executors.base import Executor, SceneJob, SceneOutcome, run_scene, scene_complete
from synth.batch.executors.local import LocalExecutor
from synth.batch.executors.ray_tasks import RayExecutor

EXECUTORS: dict[str, type] = {"local": LocalExecutor, "ray": RayExecutor}

__all__ = ["EXECUTORS", "Executor", "SceneJob", "SceneOutcome", "run_scene", "scene_complete"]
