"""The files the manifest lists: each exists and decodes, each series has the count it says."""

from __future__ import annotations

import re
import string

from s3dsg.dataset import FRAME_FILES, MANIFEST, DatasetManifest
from synth.checks.checked_dataset import CheckedDataset
from synth.checks.file_decoding import decode_file, parallel


def check_manifest_files(ds: CheckedDataset) -> None:
    """Every listed file exists and decodes; series (`{frame:06d}`, `{entity_id}`, ...) and
    folders (`exports/<format>/`) are expanded. Native frame files are left to the frame pass."""
    manifest: DatasetManifest | None = ds.models.get(MANIFEST)
    if manifest is None:
        return
    rels: list[str] = []
    for entry in manifest.files:
        if entry.path.endswith("/"):
            _check_folder(ds, entry.path)
        elif "{" in entry.path:
            rels += _expand_series(ds, entry.path, entry.count)
        elif entry.path not in ds.models:
            rels.append(entry.path)
    _decode_all(ds, rels)


def _expand_series(ds: CheckedDataset, pattern: str, count: int) -> list[str]:
    """The files of a listed series, with a problem when their number is not `count`."""
    fields = {name for _, name, _, _ in string.Formatter().parse(pattern) if name}
    if fields == {"frame"}:
        frames = ds.frames()
        if count != len(frames):
            ds.add(MANIFEST, f"series {pattern} lists {count} files, the trajectory has {len(frames)}")
        native = pattern in FRAME_FILES.values()  # decoded once, in the frame pass
        return [] if native else [pattern.format(frame=f) for f in frames]
    entities = ds.entities()
    if fields == {"entity_id"} and entities is not None:
        found = [pattern.format(entity_id=e) for e in entities]
    else:
        found = sorted(str(p.relative_to(ds.root)) for p in ds.root.glob(re.sub(r"\{[^}]*\}", "*", pattern)))
    if len(found) != count:
        ds.add(MANIFEST, f"series {pattern} lists {count} files, the dataset has {len(found)}")
    return found


def _check_folder(ds: CheckedDataset, rel: str) -> None:
    folder = ds.root / rel
    if not folder.is_dir():
        ds.add(rel, f"missing folder (listed in {MANIFEST})")
    elif not any(p.is_file() for p in folder.rglob("*")):
        ds.add(rel, "empty folder")


def _decode_all(ds: CheckedDataset, rels: list[str]) -> None:
    def check(rel: str) -> str | None:
        path = ds.root / rel
        if not path.is_file():
            return f"{rel}: missing (listed in {MANIFEST})"
        try:
            decode_file(path)
        except (ValueError, OSError) as exc:
            return f"{rel}: does not decode: {exc}"
        return None

    ds.problems.extend(p for p in parallel(check, rels) if p)
