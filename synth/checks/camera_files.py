"""The camera files agree: intrinsics, trajectory and the manifest's image size and frame count."""

from __future__ import annotations

from s3dsg.dataset import INTRINSICS, MANIFEST, TRAJECTORY
from synth.checks.checked_dataset import CheckedDataset


def check_cameras(ds: CheckedDataset) -> None:
    intrinsics, trajectory, manifest = (
        ds.models.get(INTRINSICS),
        ds.trajectory,
        ds.models.get(MANIFEST),
    )
    if intrinsics and trajectory and intrinsics != trajectory.intrinsics:
        ds.add(INTRINSICS, f"differs from the intrinsics in {TRAJECTORY}")
    k = intrinsics or (trajectory.intrinsics if trajectory else None)
    if manifest and k and (manifest.width, manifest.height) != (k.width, k.height):
        ds.add(
            MANIFEST,
            f"image size {manifest.width}x{manifest.height} but intrinsics say {k.width}x{k.height}",
        )
    if manifest and trajectory and manifest.frames != len(trajectory.poses):
        ds.add(MANIFEST, f"frame count {manifest.frames} but {TRAJECTORY} has {len(trajectory.poses)} poses")
