"""Measure ReaSoN's own cost, its wall time against a slow model server, and F1 per method.

.venv/bin/python bench/pipeline_bench.py timing DATASET [--map MAP]
    seconds per frame with at least one person outside the reasoner (cues), mean, std, p95
.venv/bin/python bench/pipeline_bench.py server DATASET --delay 1 --concurrency 4 [--map MAP]
    the openai back end against a local server answering after a fixed delay: wall time
    against (calls / concurrency) x delay
.venv/bin/python bench/pipeline_bench.py f1 DATASETS... [--methods reason,cgh]
    F1 per method with cues, overall and on remote relations only (pipeline.evaluation)
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the local Chat Completions server lives with the tests


def _run(dataset: Path, out: Path, **config):
    from pipeline.config import RunConfig
    from pipeline.run.orchestrate import run_pipeline

    return run_pipeline(dataset, out, RunConfig.model_validate(config), progress=False)


def timing(args) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        extra = {"map_path": str(args.map)} if args.map else {}
        info = _run(args.dataset, Path(tmp) / "run", **extra).info
    per = info.pipeline_seconds_per_frame
    per_sorted = sorted(per)
    print(f"{info.scene_id}: {len(per)} frames with people of {info.frames_total}")
    print(
        f"  outside the reasoner: mean {statistics.mean(per):.3f} s, std {statistics.pstdev(per):.3f} s, "
        f"p95 {per_sorted[int(0.95 * (len(per) - 1))]:.3f} s, max {per_sorted[-1]:.3f} s per frame"
    )
    for stage, values in info.stage_seconds.items():
        print(f"  {stage:<10} mean {statistics.mean(values) * 1000:.1f} ms")
    print(f"  map built in {info.map_s:.1f} s (not a per-frame stage); wall {info.wall_s:.1f} s")


def _scripted(delay_s: float):
    """A server playing a VLM: describes, proposes one remote activity per frame, declines to solve."""
    from chat_server import Reply, minimal_instance, request_schema

    def reply(body):
        schema = request_schema(body) or {}
        value = minimal_instance(schema)
        props = set(schema.get("properties", {}))
        if {"local", "remote"} <= props:
            value["remote"] = [{"person": 1, "phrase": "looking at something"}]
        return Reply(content=json.dumps(value), delay_s=delay_s)

    return reply


def server(args) -> None:
    from chat_server import ChatServer

    with tempfile.TemporaryDirectory() as tmp, ChatServer(default=_scripted(args.delay)) as srv:
        extra = {"map_path": str(args.map)} if args.map else {}
        start = time.perf_counter()
        info = _run(args.dataset, Path(tmp) / "run", method=args.method, **extra,
                    reasoner={"name": "openai", "model": "bench-model", "base_url": srv.url,
                              "concurrency": args.concurrency, "max_retries": 0}).info  # fmt: skip
        wall = time.perf_counter() - start
        bound = info.calls / args.concurrency * args.delay
        print(f"{info.scene_id}: {info.calls} calls, concurrency {args.concurrency}, delay {args.delay} s, "
              f"most in flight {srv.max_in_flight}")  # fmt: skip
        print(f"  wall {wall:.1f} s; (calls / concurrency) x delay = {bound:.1f} s; ratio {wall / bound:.2f}")


def f1(args) -> None:
    from pipeline.evaluation.relation_scores import evaluate_scene
    from pipeline.evaluation.runfolder import load_gt

    methods = args.methods.split(",")
    rows: dict[str, list] = {m: [] for m in methods}
    with tempfile.TemporaryDirectory() as tmp:
        for dataset in args.datasets:
            for m in methods:
                out = Path(tmp) / f"{dataset.name}_{m}"
                _run(dataset, out, method=m)
                rows[m].append(evaluate_scene(out, load_gt(dataset), 0.05, 0.1))
    print(f"{'method':<12} {'F1 mean':>8} {'F1 pooled':>10} {'remote R':>9} {'remote F1':>10}  (percent)")
    for m, scenes in rows.items():
        tp = sum(s.overall.tp_pred for s in scenes)
        n_pred = sum(s.overall.n_pred for s in scenes)
        tp_gt, n_gt = sum(s.overall.tp_gt for s in scenes), sum(s.overall.n_gt for s in scenes)
        p, r = tp / max(n_pred, 1), tp_gt / max(n_gt, 1)
        pooled = 2 * p * r / max(p + r, 1e-9)
        mean = statistics.mean(s.overall.f1 for s in scenes)
        rem = [s.by_kind["remote"] for s in scenes if "remote" in s.by_kind]
        r_tp, r_pred = sum(x.tp_pred for x in rem), sum(x.n_pred for x in rem)
        r_tpg, r_gt = sum(x.tp_gt for x in rem), sum(x.n_gt for x in rem)
        rp, rr = r_tp / max(r_pred, 1), r_tpg / max(r_gt, 1)
        rf = 2 * rp * rr / max(rp + rr, 1e-9)
        print(f"{m:<12} {100 * mean:8.1f} {100 * pooled:10.1f} {100 * rr:9.1f} {100 * rf:10.1f}"
              f"   ({tp_gt}/{n_gt} GT found, {r_tpg}/{r_gt} remote)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="what", required=True)
    t = sub.add_parser("timing")
    t.add_argument("dataset", type=Path)
    t.add_argument("--map", type=Path)
    s = sub.add_parser("server")
    s.add_argument("dataset", type=Path)
    s.add_argument("--delay", type=float, default=1.0)
    s.add_argument("--concurrency", type=int, default=4)
    s.add_argument("--method", default="reason")
    s.add_argument("--map", type=Path)
    f = sub.add_parser("f1")
    f.add_argument("datasets", type=Path, nargs="+")
    f.add_argument("--methods", default="reason,cgh")
    args = parser.parse_args()
    {"timing": timing, "server": server, "f1": f1}[args.what](args)


if __name__ == "__main__":
    main()
