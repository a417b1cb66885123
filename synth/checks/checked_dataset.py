"""The dataset under check: its root, the models decoded from its files, the problems found so far.

The contract's check groups (`listed_files`, `camera_files`, `id_tables`, `frame_checks`,
`reprojection`, `ground_truth`) read it and add their problems to it, in the order
`synth.checks.dataset_contract.validate_dataset` calls them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from s3dsg.camera import Trajectory
from s3dsg.dataset import MANIFEST, TRAJECTORY
from s3dsg.scene import SceneRecord


@dataclass
class CheckedDataset:
    root: Path
    models: dict[str, Any] = field(default_factory=dict)  # file -> its model, None where unusable
    problems: list[str] = field(default_factory=list)

    def add(self, rel: str, message: str) -> None:
        self.problems.append(f"{rel}: {message}")

    @property
    def trajectory(self) -> Trajectory | None:
        return self.models.get(TRAJECTORY)

    def frames(self) -> list[int]:
        if self.trajectory is not None:
            return [p.frame for p in self.trajectory.poses]
        manifest = self.models.get(MANIFEST)
        return list(range(manifest.frames)) if manifest else []

    def entities(self) -> dict[str, Any] | None:
        scene: SceneRecord | None = self.models.get("scene.json")
        return {e.id: e for e in (*scene.objects, *scene.humans)} if scene else None
