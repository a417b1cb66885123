"""Standardising raw annotator labels to frames."""

from __future__ import annotations

import json

import pytest

from annotate.analysis.labels import read_labels, standardize, write_labels
from s3dsg.cli import run
from s3dsg.errors import InputError

LABELS = [
    {
        "annotator": "a1",
        "scene": "s",
        "subject": "person_1",
        "object": "person_2",
        "phrase": "chatting with",
    },
    {
        "annotator": "a2",
        "scene": "s",
        "subject": "person_1",
        "object": "person_2",
        "phrase": "talks to",
    },
    {
        "annotator": "a3",
        "scene": "s",
        "subject": "person_1",
        "object": "tv_3",
        "phrase": "juggling near",
    },
]


def write_jsonl(path, rows) -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_standardize_assigns_frames(tmp_path) -> None:
    write_jsonl(tmp_path / "in.jsonl", LABELS)
    out = standardize(read_labels(tmp_path / "in.jsonl"))
    assert [(o.frame, o.known_frame) for o in out] == [
        ("SPEAK", True),
        ("SPEAK", True),
        ("JUGGLE", False),
    ]
    write_labels(tmp_path / "out.jsonl", out)
    assert json.loads((tmp_path / "out.jsonl").read_text().splitlines()[0])["frame"] == "SPEAK"


def test_bad_line_is_named(tmp_path) -> None:
    bad = dict(LABELS[0], subject="person 1")
    write_jsonl(tmp_path / "in.jsonl", [LABELS[0], bad])
    with pytest.raises(InputError, match=r"in\.jsonl: line 2: subject"):
        list(read_labels(tmp_path / "in.jsonl"))
    (tmp_path / "in.jsonl").write_text("{oops\n")
    with pytest.raises(InputError, match="line 1: malformed JSON"):
        list(read_labels(tmp_path / "in.jsonl"))


def test_cli_writes_nothing_on_bad_input(tmp_path, capsys) -> None:
    write_jsonl(tmp_path / "in.jsonl", [LABELS[0], {"annotator": "a"}])
    out = tmp_path / "out.jsonl"
    out.write_text("previous\n")
    assert run(["annotate", "standardize", str(tmp_path / "in.jsonl"), "--out", str(out)]) == 2
    assert out.read_text() == "previous\n"
    write_jsonl(tmp_path / "in.jsonl", LABELS)
    assert run(["annotate", "standardize", str(tmp_path / "in.jsonl"), "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 3
    assert "SPEAK" in capsys.readouterr().out
