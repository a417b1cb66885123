"""`make demo`'s script runs end to end (on the tiny preset, to keep the suite short)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_demo_script_runs_every_job(tmp_path):
    env = {**os.environ, "OUT": str(tmp_path), "PRESET": "tiny"}
    done = subprocess.run(["bash", str(ROOT / "scripts/demo.sh")], env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert (tmp_path / "scene/manifest.json").is_file()
    annotated = json.loads((tmp_path / "annotated_relationships.json").read_text())
    assert annotated["relationships"] and (tmp_path / "agreement.png").is_file()
    assert (tmp_path / "graph.compact.json").is_file()
    for method in ("reason", "cgh"):
        report = json.loads((tmp_path / f"run_{method}" / "report" / "report.json").read_text())
        assert report["scenes"][0]["overall"]["n_gt"] > 0
    assert (tmp_path / "run_reason" / "navigation" / "navigation.png").is_file()
