"""`s3dsg annotate`: accounts, simulate, aggregate, agreement and export from the command line."""

from __future__ import annotations

import csv
import json
import stat
from pathlib import Path

import pytest
from dataset_fixture import make_dataset
from PIL import Image

from annotate.db.store import LabelStore
from s3dsg.cli import run
from s3dsg.io import read_model
from s3dsg.relations import RelationshipsFile


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("ds") / "scene", frames=2, width=32, height=24)


def test_add_annotators_prints_each_token_once(tmp_path, capsys):
    db = tmp_path / "labels.db"
    assert run(["annotate", "add-annotators", "--db", str(db), "ana", "ben"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()[1:]
    tokens = dict(line.split() for line in lines)
    assert set(tokens) == {"ana", "ben"}
    assert LabelStore(db).authenticate("ben", tokens["ben"]).name == "ben"
    assert run(["annotate", "add-annotators", "--db", str(db), "ana"]) == 2
    assert "already exists" in capsys.readouterr().err


def test_tokens_can_go_to_an_owner_only_file(tmp_path, capsys):
    db, out = tmp_path / "labels.db", tmp_path / "tokens.txt"
    assert run(["annotate", "add-annotators", "--db", str(db), "ana", "--tokens-out", str(out)]) == 0
    assert "ana" in out.read_text() and stat.S_IMODE(out.stat().st_mode) == 0o600
    assert out.read_text().split()[1] not in capsys.readouterr().out


def test_simulated_annotators_aggregate_back_to_the_ground_truth(tmp_path, dataset, capsys):
    db, out = tmp_path / "labels.db", tmp_path / "relations.json"
    assert run(["annotate", "simulate", str(dataset), "--db", str(db), "--seed", "3", "--noise", "0"]) == 0
    assert run(["annotate", "aggregate", "--db", str(db), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "at least 4: 2" in printed and "at least 6: 2" in printed
    got = read_model(out, RelationshipsFile)
    truth = read_model(dataset / "relationships.json", RelationshipsFile)
    assert got.scene_id == truth.scene_id
    key = lambda r: (r.subject, r.frame, r.object, r.kind)  # noqa: E731
    assert sorted(map(key, got.relationships)) == sorted(map(key, truth.relationships))
    assert all(r.count == 9 for r in got.relationships)


def test_agreement_and_exports(tmp_path, dataset, capsys):
    db = tmp_path / "labels.db"
    assert run(["annotate", "simulate", str(dataset), "--db", str(db), "--seed", "1", "--noise", "0.2"]) == 0
    heat = tmp_path / "heat.png"
    assert run(["annotate", "agreement", "--db", str(db), "--heatmap", str(heat)]) == 0
    assert "alpha" in capsys.readouterr().out.lower()
    with Image.open(heat) as im:
        assert im.format == "PNG"
    labels = LabelStore(db).all_labels()
    assert run(["annotate", "export", "--db", str(db), "--out", str(tmp_path / "l.jsonl")]) == 0
    rows = [json.loads(line) for line in (tmp_path / "l.jsonl").read_text().splitlines()]
    assert [r["uid"] for r in rows] == [x.uid for x in labels]
    assert run(["annotate", "export", "--db", str(db), "--out", str(tmp_path / "l.csv")]) == 0
    with (tmp_path / "l.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [(r["annotator"], r["phrase"]) for r in table] == [(x.annotator, x.phrase) for x in labels]
    assert run(["annotate", "export", "--db", str(db), "--audit", "--out", str(tmp_path / "a.csv")]) == 0
    assert (tmp_path / "a.csv").read_text().splitlines()[0].startswith("seq,")


def test_progress_lists_each_annotator_and_scene(tmp_path, dataset, capsys):
    db = tmp_path / "labels.db"
    assert (
        run(["annotate", "simulate", str(dataset), "--db", str(db), "--seed", "1", "--annotators", "2"]) == 0
    )
    capsys.readouterr()
    assert run(["annotate", "progress", "--db", str(db)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["sim01", "fixture_room", "2", "0", "of", "1"] and len(lines) == 3


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["aggregate", "--db", "{tmp}/none.db", "--out", "{tmp}/r.json"], "no such label database"),
        (["agreement", "--db", "{tmp}/none.db"], "no such label database"),
        (["export", "--db", "{tmp}/none.db", "--out", "{tmp}/x.txt"], "cannot tell the format"),
        (["serve", "{tmp}", "--db", "{tmp}/new.db"], "no annotators yet"),
        (["simulate", "{tmp}/nowhere", "--db", "{tmp}/new.db", "--seed", "1"], "no such dataset folder"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    argv = ["annotate", *(a.format(tmp=tmp_path) for a in args)]
    assert run(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "r.json").exists()


def test_aggregate_asks_which_scene_when_there_are_several(tmp_path, dataset, capsys):
    db = tmp_path / "labels.db"
    other = make_dataset(tmp_path / "other", frames=2, width=32, height=24)
    record = json.loads((other / "scene.json").read_text())
    record["scene_id"] = "second_room"
    (other / "scene.json").write_text(json.dumps(record))
    for root in (dataset, other):
        assert run(["annotate", "simulate", str(root), "--db", str(db), "--seed", "1"]) == 0
    assert run(["annotate", "aggregate", "--db", str(db), "--out", str(tmp_path / "r.json")]) == 2
    assert "--scene" in capsys.readouterr().err
    out = tmp_path / "r.json"
    assert run(["annotate", "aggregate", "--db", str(db), "--out", str(out), "--scene", "second_room"]) == 0
    assert read_model(out, RelationshipsFile).scene_id == "second_room"


def test_serve_prints_where_it_listens_and_answers_there(tmp_path, dataset):
    import subprocess
    import sys
    import urllib.request

    from serve_fixture import free_port

    db = tmp_path / "labels.db"
    assert run(["annotate", "add-annotators", "--db", str(db), "ana"]) == 0
    port = free_port()
    cmd = [
        sys.executable,
        "-m",
        "s3dsg",
        "annotate",
        "serve",
        str(dataset),
        "--db",
        str(db),
        "--port",
        str(port),
    ]
    server = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = next(line for line in server.stdout if line.startswith("annotating"))
        assert f"http://127.0.0.1:{port}" in line and "(1 person)" in line
        with urllib.request.urlopen(f"http://127.0.0.1:{port}", timeout=10) as page:
            assert page.status == 200
        assert LabelStore(db).scene_ids() == ["fixture_room"]
    finally:
        server.terminate()
        server.wait(timeout=10)
