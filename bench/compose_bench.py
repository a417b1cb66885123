"""Time `compose` for a preset over several seeds (the body model's one-off build excluded).

Run: .venv/bin/python bench/compose_bench.py [--preset benchmark] [--seeds 0 1 2 3 4]
Prints per-seed times for composing and for writing the outputs, and the frames covered.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="benchmark")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    args = parser.parse_args()

    from synth.config import load_config
    from synth.home.compose import compose
    from synth.home.output import write_composed
    from synth.people.body import get_model

    t0 = time.perf_counter()
    get_model()  # the one-off build (or cache load) is not part of a scene's time
    print(f"body model ready in {time.perf_counter() - t0:.1f} s")
    config = load_config(args.preset)
    times, frames = [], set()
    for seed in args.seeds:
        start = time.perf_counter()
        composed = compose(config, seed)
        mid = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            write_composed(Path(tmp), composed, config, seed)
        end = time.perf_counter()
        record = composed.record
        frames |= {r.frame for r in record.relationships}
        times.append(end - start)
        print(
            f"seed {seed}: compose {mid - start:5.1f} s, write {end - mid:4.1f} s,"
            f" total {end - start:5.1f} s; {len(record.humans)} people, {len(record.objects)} objects,"
            f" {len(record.relationships)} relations"
        )
    print(f"{args.preset}: median {statistics.median(times):.1f} s, max {max(times):.1f} s per scene")
    print(f"frames covered over the batch: {', '.join(sorted(frames))} ({len(frames)})")


if __name__ == "__main__":
    main()
