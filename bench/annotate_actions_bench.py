"""CPU of one annotator's actions in the server process: choose a target, type the phrase, add.

Run: .venv/bin/python bench/annotate_actions_bench.py [--adds 60] [--rounds 3]

One server (in this process) serves `annotate_bench`'s synthetic room; one websocket client
(`tests/viser_probe.py`) is connected so every update is really serialised and sent. The
actions are called directly, one at a time, with no other client, so the figures are each
action's own thread CPU time (`time.thread_time`), free of the contention `annotate_bench`
measures. Before timing, every target is chosen once (the page's boxes exist, the caches are
warm), so these are the steady-state costs. Each round's median per action is printed, with
the CPU of viser's event loop thread (sending the updates) per add.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from annotate_bench import PHRASES, machine, synthetic_scene, write_frames


def thread_cpu(name_prefix: str) -> float:
    """Summed CPU seconds of the live threads whose name starts with `name_prefix`."""
    total = 0.0
    for thread in threading.enumerate():
        if thread.name.startswith(name_prefix) and thread.ident is not None:
            with contextlib.suppress(OSError, AttributeError):  # not Linux, or the thread just ended
                total += time.clock_gettime(time.pthread_getcpuclockid(thread.ident))
    return total


def run_round(adds: int) -> dict[str, float]:
    from serve_fixture import free_port
    from viser_probe import BackgroundLoop, ProbeClient

    from annotate.app import serve_annotator
    from annotate.db.store import LabelStore

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "scene"
        write_frames(root, 30)
        scene = synthetic_scene(root, 30)
        store = LabelStore(Path(tmp) / "labels.sqlite")
        token = store.add_annotators(["a1"])["a1"]
        server = serve_annotator(scene, store, port=free_port(), block=False)
        loop, client = BackgroundLoop(), None
        try:
            client = ProbeClient(server.url)
            loop.run(client.connect())
            deadline = time.monotonic() + 30
            while not server.sessions and time.monotonic() < deadline:
                time.sleep(0.02)
            session = next(iter(server.sessions.values()))
            session.ready.wait(30)
            if not session.login("a1", token):
                raise RuntimeError("the benchmark's annotator could not log in")
            person = scene.humans[0].id
            session.choose_person(person)
            targets = [e.id for e in scene.targets if e.id != person]
            for target in targets:  # warm: every box made, every cache filled
                session.choose_target(target)
            combos = [(t, p) for p in PHRASES for t in targets][:adds]
            costs: dict[str, list[float]] = {"choose_target": [], "set_phrase": [], "add": []}
            loop_before = thread_cpu("Thread-")  # viser's event loop runs on an unnamed thread
            for target, phrase in combos:
                steps = (("choose_target", session.choose_target, (target,)),
                         ("set_phrase", session.set_phrase, (phrase,)), ("add", session.add, ()))  # fmt: skip
                for name, call, call_args in steps:
                    start = time.thread_time()
                    call(*call_args)
                    costs[name].append((time.thread_time() - start) * 1000)
                time.sleep(0.005)  # let the event loop send this add's updates
            loop_ms = (thread_cpu("Thread-") - loop_before) / len(combos) * 1000
        finally:
            if client is not None:
                loop.run(client.close())
            loop.stop()
            server.stop()
    result = {name: statistics.median(values) for name, values in costs.items()}
    result["event loop per add"] = loop_ms
    return result


def main() -> None:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=formatter)
    parser.add_argument("--adds", type=int, default=60)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.adds < 1 or args.rounds < 1:
        parser.error("--adds and --rounds must be at least 1")
    print(f"machine: {machine()}")
    for k in range(args.rounds):
        result = run_round(args.adds)
        parts = ", ".join(f"{name} {ms:.2f} ms" for name, ms in result.items())
        print(f"round {k + 1} ({args.adds} adds, median thread CPU): {parts}")


if __name__ == "__main__":
    main()
