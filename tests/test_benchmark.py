"""`s3dsg synth benchmark`: the local and Ray executors make the same datasets byte for byte,
a scene whose worker process is killed is redone, a rerun skips finished scenes, the
summary counts what the datasets hold, and bad flags are one line and exit 2."""

from __future__ import annotations

import hashlib
import shutil
import sys
from pathlib import Path

import pytest

from s3dsg.cli import run
from synth.batch.executors.base import KILL_AFTER_FRAMES, KILL_HOOK_ENV

SEED = 2  # both tiny scenes of batch seed 2 compose and plan a path at 6 frames
FRAMES = 6
SCENES = 2


@pytest.fixture(scope="module")
def config():
    from synth.batch.runner import with_frames
    from synth.config import load_config

    cfg = with_frames(load_config("tiny"), FRAMES)
    return cfg.model_copy(update={"camera": cfg.camera.model_copy(update={"width": 96, "height": 72})})


def tree_hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def local_batch(tmp_path_factory, config):
    """A two-scene batch on two local processes; scene 1's worker dies mid-scene once."""
    from synth.batch.runner import run_benchmark

    root = tmp_path_factory.mktemp("local")
    marker = root / "killed"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(KILL_HOOK_ENV, f"1:{marker}")
        result = run_benchmark(config, SCENES, SEED, root / "batch", executor="local", workers=2)
    return root / "batch", result, marker


def test_local_executor_redoes_a_killed_scene(local_batch) -> None:
    from s3dsg.dataset import FRAME_FILES, frame_path

    out, result, marker = local_batch
    assert marker.is_file()  # the hook fired: a worker died after writing part of scene 1
    assert result.timings["pool_restarts"] == 1.0
    assert sorted(result.outcomes) == [0, 1]
    assert not any(o.error or o.skipped for o in result.outcomes.values())
    # scene 1 was resumed: only the frames the killed attempt had not written were rendered again
    assert result.outcomes[1].rendered == FRAMES - KILL_AFTER_FRAMES
    for name in ("scene_000", "scene_001"):
        assert (out / name / "manifest.json").is_file()
        for kind in FRAME_FILES:
            assert all(frame_path(out / name, kind, f).is_file() for f in range(FRAMES))  # type: ignore[arg-type]
        assert not list((out / name).rglob(".*.tmp"))  # no temporary file of a killed attempt is left


def test_ray_makes_the_same_datasets_and_redoes_a_killed_scene(local_batch, tmp_path, monkeypatch, config):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install .[ray])")
    from synth.batch.runner import run_benchmark

    local_out, _, _ = local_batch
    marker = tmp_path / "killed"
    monkeypatch.setenv(KILL_HOOK_ENV, f"0:{marker}")  # Ray's workers inherit the driver's environment
    try:
        result = run_benchmark(config, SCENES, SEED, tmp_path / "batch", executor="ray", workers=2)
    finally:
        ray.shutdown()
    assert not ray.is_initialized()
    assert marker.is_file()  # scene 0's first worker died; Ray's retry finished it
    assert result.outcomes[0].rendered == FRAMES - KILL_AFTER_FRAMES
    # Each scene was killed once, under one executor or the other: equal trees also show that a
    # resumed scene equals an uninterrupted one byte for byte.
    assert tree_hashes(tmp_path / "batch") == tree_hashes(local_out)


def test_rerun_skips_finished_scenes_and_finishes_the_rest(local_batch, tmp_path, config) -> None:
    from synth.batch.runner import run_benchmark

    out, _, _ = local_batch
    copy = tmp_path / "batch"
    shutil.copytree(out, copy)
    before = tree_hashes(copy)
    (copy / "scene_001" / "manifest.json").unlink()  # scene 1 interrupted after its last frame...
    (copy / "scene_001" / "frames" / "rgb" / "000003.jpg").unlink()  # ...or with a frame missing
    (copy / "summary.md").unlink()
    result = run_benchmark(config, SCENES, SEED, copy, executor="local", workers=1)
    assert result.outcomes[0].skipped and result.outcomes[0].pid == 0  # never sent to a worker
    assert not result.outcomes[1].skipped and result.outcomes[1].rendered == 1
    assert tree_hashes(copy) == before


def test_summary_counts_what_the_datasets_hold(local_batch) -> None:
    import pandas as pd

    from s3dsg.codecs import read_rgb
    from s3dsg.io import read_model
    from s3dsg.queries import QueriesFile
    from s3dsg.relations import RelationshipsFile
    from s3dsg.scene import SceneRecord

    out, _, _ = local_batch
    table = pd.read_csv(out / "summary.csv", keep_default_na=False)
    assert list(table["scene"]) == ["scene_000", "scene_001", "total"]
    people = relations = remote = points = queries = 0
    for i, name in enumerate(("scene_000", "scene_001")):
        record = read_model(out / name / "scene.json", SceneRecord)
        rels = read_model(out / name / "relationships.json", RelationshipsFile).relationships
        qs = read_model(out / name / "queries.json", QueriesFile).queries
        row = table.iloc[i]
        assert row["people"] == len(record.humans) and row["relations"] == len(rels)
        assert row["remote"] == sum(r.kind == "remote" for r in rels)
        assert row["SIT_local"] == sum(r.frame == "SIT" and r.kind == "local" for r in rels)
        assert row["answer_points"] == sum(len(q.answers) for q in qs)
        assert row["frames"] == FRAMES and 0 <= row["frames_with_person"] <= FRAMES
        people, relations, remote = people + len(record.humans), relations + len(rels), remote + row["remote"]
        points, queries = points + row["answer_points"], queries + len(qs)
    total = table.iloc[-1]
    assert (total["people"], total["relations"], total["remote"]) == (people, relations, remote)
    assert (total["answer_points"], total["queries"]) == (points, queries)
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert f"| Total unique humans | {people} |" in md
    assert f"| Answer points (answers over all queries) | {points} |" in md
    assert "## Coverage" in md and "## Camera" in md and "frames with a person" in md
    sheet = read_rgb(out / "contact_sheet.png")
    assert sheet.shape[1] == 4 * 200 and sheet.shape[0] == SCENES * 150  # 96x72 frames thumbed to 200x150


BASE = ["synth", "benchmark", "--preset", "tiny", "--scenes", "2", "--seed", "2"]


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--scenes", "0"], "--scenes"),
        (["--executor", "spark"], "spark"),
        (["--workers", "0"], "--workers"),
        (["--format", "nerf"], "nerf"),
        (["--ray-address", "auto"], "--ray-address"),
    ],
)
def test_bad_flags_are_one_line_and_exit_2(tmp_path, capsys, args, named) -> None:
    assert run([*BASE, "--out", str(tmp_path / "b"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0]
    assert not (tmp_path / "b").exists()


def test_a_folder_of_another_batch_is_refused(local_batch, capsys) -> None:
    out, _, _ = local_batch
    before = tree_hashes(out)
    assert run([*BASE, "--frames", str(FRAMES), "--seed", "3", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "seed 2" in err[0]
    assert tree_hashes(out) == before


def test_missing_ray_names_the_extra(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    assert run([*BASE, "--executor", "ray", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install .[ray]" in err[0]
