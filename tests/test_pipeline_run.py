"""The whole pipeline on a tiny generated dataset with the offline `cues` reasoner."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from pipeline.config import RunConfig
from pipeline.dataset import FORBIDDEN, RobotDataset
from pipeline.run import run_pipeline
from s3dsg.cli import run as cli
from s3dsg.graph import SocialSceneGraph
from s3dsg.relations import RelationshipsFile

FRAMES = 10
SEED = 5


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from synth.config import load_config
    from synth.generate import generate

    cfg = load_config("tiny")
    config = cfg.model_copy(
        update={"camera": cfg.camera.model_copy(update={"width": 320, "height": 240, "frames": FRAMES})}
    )
    out = tmp_path_factory.mktemp("tiny") / "scene"
    assert generate(config, SEED, out, formats=["replica"], progress=False).complete
    return out


@pytest.fixture(scope="module")
def reason_run(dataset, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "reason"
    run_pipeline(dataset, out, RunConfig(), progress=False)
    return out


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_a_run_writes_its_graph_predictions_trace_and_info(reason_run, dataset):
    graph = SocialSceneGraph.load(reason_run / "graph.json")
    assert graph.humans, "people are reconstructed as nodes"
    assert all((reason_run / n.point_cloud).is_file() for n in graph.nodes())
    predicted = RelationshipsFile.model_validate_json((reason_run / "relationships.json").read_text())
    assert predicted.relationships == graph.activity_edges
    assert {e.frame for e in graph.activity_edges} & {"SIT", "STAND", "COOK", "USE", "SEE"}
    stages = [json.loads(line)["stage"] for line in (reason_run / "trace.jsonl").read_text().splitlines()]
    assert {"detect", "describe", "propose", "consolidate"} <= set(stages)
    info = json.loads((reason_run / "run.json").read_text())
    assert info["frames_with_people"] > 0 and info["calls"] >= 2 * info["frames_with_people"]
    assert len(info["pipeline_seconds_per_frame"]) == info["frames_with_people"]
    # the pipeline numbers its people itself: its ids are not read from the dataset
    assert {h.id for h in graph.humans} == {f"person_{k}" for k in range(1, len(graph.humans) + 1)}


def test_the_run_never_reads_the_ground_truth(dataset, reason_run, tmp_path):
    blind = tmp_path / "blind"
    shutil.copytree(dataset, blind)
    for name in FORBIDDEN:
        path = blind / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
    assert not (blind / "scene.json").exists() and not (blind / "relationships.json").exists()
    out = tmp_path / "run"
    run_pipeline(blind, out, RunConfig(), progress=False)
    a, b = _files(reason_run), _files(out)
    assert a.keys() == b.keys()
    for name in a:
        if name != "run.json":  # timings and the dataset's path differ; everything else is equal
            assert a[name] == b[name], name


def test_the_dataset_view_refuses_ground_truth_files(dataset):
    view = RobotDataset(dataset)
    for name in ("relationships.json", "scene.json", "pointclouds/scene.ply", "queries.json"):
        with pytest.raises(PermissionError):
            view.path(name)


@pytest.mark.parametrize("method", ["cgh", "reason-wobd"])
def test_the_baselines_run_with_the_same_parts(dataset, tmp_path, method):
    out = tmp_path / method
    run_pipeline(dataset, out, RunConfig(method=method), progress=False)
    info = json.loads((out / "run.json").read_text())
    stages = {json.loads(line)["stage"] for line in (out / "trace.jsonl").read_text().splitlines()}
    if method == "cgh":
        assert "relate" in stages and not stages & {"describe", "solve", "context"}
        assert info["calls"] == info["frames_with_people"] and info["edges_pruned"] == 0
    else:
        assert "describe_propose" in stages and "describe" not in stages


def test_bad_input_is_one_line_and_exit_2(dataset, reason_run, tmp_path, capsys):
    assert cli(["pipeline", "run", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    assert "not a dataset" in capsys.readouterr().err
    other = json.loads((reason_run / "map" / "map.json").read_text()) | {"scene_id": "another_scene"}
    (tmp_path / "map.json").write_text(json.dumps(other))
    assert (
        cli(
            [
                "pipeline",
                "run",
                str(dataset),
                "--out",
                str(tmp_path / "r"),
                "--map",
                str(tmp_path / "map.json"),
            ]
        )
        == 2
    )
    assert "another_scene" in capsys.readouterr().err


def test_conceptgraphs_detections_and_an_imported_map_plug_in(dataset, reason_run, tmp_path, capsys):
    # our Replica export's gsa_detections_gt, read as a ConceptGraphs user's detections would be
    out = tmp_path / "cg"
    config = RunConfig(detections="conceptgraphs", map_path=str(reason_run / "map" / "map.json"))
    run_pipeline(dataset, out, config, progress=False)
    graph = SocialSceneGraph.load(out / "graph.json")
    assert graph.humans and graph.activity_edges
    info = json.loads((out / "run.json").read_text())
    assert info["detections"] == "conceptgraphs" and info["frames_with_people"] > 0
    assert cli(["pipeline", "map", str(dataset), "--out", str(tmp_path / "m" / "map.json"),
                "--detections", "conceptgraphs", "--no-progress"]) == 0  # fmt: skip
    assert (tmp_path / "m" / "map.json").is_file()
