"""Round trip of adding a relation in the browser annotator, with nine annotators connected at once.

Run: .venv/bin/python bench/annotate_bench.py [--clients 9] [--adds 12] [--playing 3] [--think-ms 0]
     [--spread] [--target-ms 100] [--split-cores]

The lab's cases (issue 19): `--clients 9` (back to back, target 50 ms) and `--clients 30
--think-ms 1000` (each annotator adding once a second, target 100 ms). All clients start
adding at the same instant, so with a pause the adds come in bursts of `--clients` at once
(clients drift apart only by their round trips); `--spread` starts them at even phases of
the pause instead, as independent people would.

The server runs in its own process (as in use); nine real websocket clients speaking viser's
protocol (`tests/viser_probe.py`) connect, each logs in as a different annotator and labels one
person, and waits for the shared scene (points, boxes) to arrive, as a person waits for the
page to draw. Each add is timed from the client sending its "Add" click to the updated relation
list (the row with the new phrase) arriving back at that client. Afterwards every add is
looked up in the database (annotator, person, target, phrase): nothing may be lost, and the
exit status is 1 if anything is or the p95 misses the target. The server's CPU time over the
adds (`/proc`, every thread of its process) is printed per add. `--playing` clients play the
robot's video (5 fps image updates) meanwhile. By default every client adds back to back,
far faster than people do. The clients run on the server's machine; `--split-cores` gives the
server a CPU of its own and the clients the others, as browsers on machines of their own would.
The scene is synthetic: a 9 x 7 m room with 5 people, 16 objects, 250k points and a 300-frame
640x480 video.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from annotate.annotation_scene import AnnotationScene, SceneEntity
from s3dsg.geometry import Box3D

# the websocket client (`viser_probe`) lives with the tests
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

OBJECTS = ["sofa", "table", "chair", "chair", "chair", "chair", "tv", "bed", "lamp", "shelf", "plant", "desk",
           "laptop", "book", "cup", "fridge"]  # fmt: skip
PHRASES = ["looking at", "talking to", "sitting on", "touching", "walking towards", "holding", "pointing at",
           "leaning on", "listening to", "reaching for", "standing next to", "waving at"]  # fmt: skip
ROOM = (9.0, 7.0, 2.7)
Added = list[tuple[str, str, str, str]]  # (annotator, person, target, phrase) of each acknowledged add


def synthetic_scene(root: Path, frames: int, seed: int = 0) -> AnnotationScene:
    """The same scene in every process for the same seed; frames are written once, under `root`."""
    from s3dsg.camera import CameraIntrinsics, CameraPose, Trajectory, look_at

    rng = np.random.default_rng(seed)
    entities, counts = [], {}
    for name in OBJECTS:
        counts[name] = counts.get(name, 0) + 1
        size = rng.uniform(0.3, 1.6, 3) * (1, 1, 0.7)
        centre = (*rng.uniform((1, 1), (ROOM[0] - 1, ROOM[1] - 1)), size[2] / 2)
        box = Box3D(center=tuple(centre), extent=tuple(size))
        entities.append(SceneEntity(id=f"{name}_{counts[name]}", class_name=name, human=False, box=box,
                                    point=tuple(centre)))  # fmt: skip
    for k in range(5):
        x, y = rng.uniform((1, 1), (ROOM[0] - 1, ROOM[1] - 1))
        box = Box3D(center=(x, y, 0.85), extent=(0.5, 0.4, 1.7))
        entities.append(SceneEntity(id=f"person_{k + 1}", class_name="person", human=True, box=box,
                                    point=(x, y, 1.6)))  # fmt: skip
    ceiling = Box3D(center=(ROOM[0] / 2, ROOM[1] / 2, ROOM[2]), extent=(ROOM[0], ROOM[1], 0.02))
    entities.append(SceneEntity(id="ceiling_1", class_name="ceiling", human=False, box=ceiling,
                                point=ceiling.center))  # fmt: skip
    scene = AnnotationScene("bench_room", root, entities)
    n = 250_000
    scene.points = (rng.uniform(0, 1, (n, 3)) * ROOM).astype(np.float32)
    scene.points[: n // 5, 2] = ROOM[2]  # a ceiling layer, which the page hides
    scene.colours = rng.integers(60, 230, (n, 3), dtype=np.uint8)
    intrinsics = CameraIntrinsics.from_fov(640, 480, 70.0)
    poses = []
    for k in range(frames):
        a = 2 * np.pi * k / frames
        eye = (ROOM[0] / 2 + 3 * np.cos(a), ROOM[1] / 2 + 2.5 * np.sin(a), 1.5)
        poses.append(CameraPose.from_matrix(k, look_at(eye, (ROOM[0] / 2, ROOM[1] / 2, 0.8))))
    scene.trajectory = Trajectory(intrinsics=intrinsics, poses=poses)
    return scene


def write_frames(root: Path, frames: int) -> None:
    from PIL import Image

    from s3dsg.dataset import frame_path

    rng = np.random.default_rng(1)
    base = np.linspace(0, 255, 640, dtype=np.uint8)[None, :, None].repeat(480, 0).repeat(3, 2)
    for k in range(frames):
        path = frame_path(root, "rgb", k)
        path.parent.mkdir(parents=True, exist_ok=True)
        noise = rng.integers(0, 40, (480, 640, 3), dtype=np.uint8)
        Image.fromarray(np.roll(base, 7 * k, axis=1) // 2 + noise).save(path, quality=85)


def serve(root: Path, db: Path, port: int, frames: int) -> None:
    """The server process."""
    from annotate.app import serve_annotator
    from annotate.db.store import LabelStore

    serve_annotator(synthetic_scene(root, frames), LabelStore(db), port=port, block=True)


async def annotator(url: str, name: str, token: str, person: str, targets: list[str], adds: int, play: bool,
                    think: float, start: asyncio.Barrier, added: Added, on_start: Callable[[], None],
                    delay: float = 0.0) -> list[float]:  # fmt: skip
    """One annotator's client: log in, choose a person, then time `adds` additions (kept in `added`)."""
    from viser_probe import ProbeClient

    c = ProbeClient(url)
    await c.connect()
    await c.wait_for(lambda: c.has_text("Log in with your name"), timeout=60)
    await c.set_value("name", name)
    await c.set_value("token", token)
    await c.click("Log in")
    await c.wait_for(lambda: c.has_text("logged in as"), timeout=60)
    await c.set_value("person", person)
    await c.wait_for(lambda: c.has_text(f"for **{person}**"), timeout=30)
    await c.wait_for(lambda: c.replayed, timeout=120)  # the scene is on screen, as a person would wait for
    if play:
        await c.click("Play")
    if await start.wait() == 0:  # everyone logged in: now add at once
        on_start()
    await asyncio.sleep(delay)  # --spread: this client's phase within the pause
    combos = [(t, p) for p in PHRASES for t in targets if t != person]
    times = []
    for target, phrase in combos[:adds]:
        await c.set_value("target", target)
        await c.set_value("phrase", phrase)
        row = f"| {target} | {phrase} |"
        arrived = asyncio.Event()
        stamp: list[float] = []

        def seen(m: dict, row=row, arrived=arrived, stamp=stamp) -> None:
            if m.get("type") == "GuiUpdateMessage" and row in m["updates"].get("_markdown", ""):
                stamp.append(time.perf_counter())
                arrived.set()

        unwatch = c.watch(seen)
        sent = time.perf_counter()
        await c.click("Add")
        await asyncio.wait_for(arrived.wait(), timeout=30)
        unwatch()
        times.append((stamp[0] - sent) * 1000)
        added.append((name, person, target, phrase))
        if think:
            await asyncio.sleep(think)
    await c.close()
    return times


async def run_clients(url: str, tokens: dict[str, str], people: list[str], targets: list[str],
                      args: argparse.Namespace, added: Added, server_pid: int) -> list[float]:  # fmt: skip
    start = asyncio.Barrier(len(tokens))

    def on_start() -> None:
        args.cpu_at_start = process_cpu_seconds(server_pid)
        if args.mark_start:  # for attaching a profiler to the server for the adds alone
            Path(args.mark_start).write_text(str(server_pid))

    runs = [
        annotator(url, name, token, people[i % len(people)], targets, args.adds, i < args.playing,
                  args.think_ms / 1000, start, added, on_start,
                  delay=i / len(tokens) * args.think_ms / 1000 if args.spread else 0.0)
        for i, (name, token) in enumerate(tokens.items())
    ]  # fmt: skip
    per_client = await asyncio.gather(*runs)
    args.cpu_of_adds = process_cpu_seconds(server_pid) - args.cpu_at_start
    args.first_adds = [times[0] for times in per_client if times]  # the one burst --spread avoids
    return [ms for times in per_client for ms in times]


def split_cores(server_pid: int) -> None:
    """The server's process (all its threads) on CPU 0, this one (the clients) on the rest."""
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        sys.exit("--split-cores needs at least two CPUs")
    for tid in os.listdir(f"/proc/{server_pid}/task"):  # threads started later inherit it
        os.sched_setaffinity(int(tid), {cpus[0]})
    os.sched_setaffinity(0, set(cpus[1:]))


def process_cpu_seconds(pid: int) -> float:
    """User + system CPU time of process `pid`, all its threads (Linux `/proc`; 0 elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        names = [line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                 if line.startswith("model name")]  # fmt: skip
        cpu = names[0] if names else cpu
    except OSError:
        pass
    import viser

    return (f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, viser {viser.__version__}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--clients", type=int, default=9)
    parser.add_argument("--adds", type=int, default=12, help="adds per client")
    parser.add_argument("--playing", type=int, default=3, help="clients playing the video meanwhile")
    parser.add_argument("--think-ms", type=float, default=0.0, help="pause between one client's adds")
    parser.add_argument(
        "--spread",
        action="store_true",
        help="start the clients at even phases within --think-ms, not all at once",
    )
    parser.add_argument("--target-ms", type=float, default=100.0, help="the p95 to meet")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--mark-start", metavar="FILE", help="write the server's pid here as the adds start")
    parser.add_argument(
        "--split-cores",
        action="store_true",
        help="run the server on the first CPU and the clients on the others (Linux), as when the "
        "browsers are on machines of their own",
    )
    parser.add_argument("--serve", nargs=3, metavar=("ROOT", "DB", "PORT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(Path(args.serve[0]), Path(args.serve[1]), int(args.serve[2]), args.frames)
        return

    from annotate.db.store import LabelStore

    with tempfile.TemporaryDirectory() as tmp:
        root, db = Path(tmp) / "scene", Path(tmp) / "labels.sqlite"
        write_frames(root, args.frames)
        scene = synthetic_scene(root, args.frames)
        store = LabelStore(db)
        tokens = store.add_annotators([f"annotator_{i + 1}" for i in range(args.clients)])
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        cmd = [
            sys.executable,
            __file__,
            "--serve",
            str(root),
            str(db),
            str(port),
            "--frames",
            str(args.frames),
        ]
        server = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
        if args.split_cores:
            split_cores(server.pid)
        try:
            _wait_for_port(port)
            people = [e.id for e in scene.humans]
            targets = [e.id for e in scene.targets]
            t0 = time.perf_counter()
            added: Added = []
            url = f"ws://127.0.0.1:{port}"
            times = asyncio.run(run_clients(url, tokens, people, targets, args, added, server.pid))
            wall = time.perf_counter() - t0
        finally:
            server.terminate()
            server.wait(timeout=10)
        saved = {(lab.annotator, lab.subject, lab.object, lab.phrase) for lab in store.all_labels()}
    times.sort()
    p50, p95 = statistics.median(times), times[max(0, int(np.ceil(0.95 * len(times))) - 1)]
    print(f"machine: {machine()}" + ("; server on CPU 0, clients on the others" if args.split_cores else ""))
    pause = f"{args.think_ms:.0f} ms apart" if args.think_ms else "back to back"
    pause += ", starts spread over the pause" if args.spread and args.think_ms else ""
    playing = min(args.playing, args.clients)
    print(f"{args.clients} clients, {len(times)} adds ({args.adds} each, {pause}), "
          f"{playing} playing the video; {wall:.1f} s in all")  # fmt: skip
    print(f"add -> updated list round trip: p50 {p50:.1f} ms, p95 {p95:.1f} ms, max {times[-1]:.1f} ms")
    first = sorted(args.first_adds)
    print(f"each client's first add (started together unless --spread): "
          f"p50 {statistics.median(first):.1f} ms, max {first[-1]:.1f} ms")  # fmt: skip
    per_add = args.cpu_of_adds / len(times) * 1000
    print(f"server CPU while they added: {args.cpu_of_adds:.1f} s, {per_add:.1f} ms per add (video included)")
    lost = [a for a in added if a not in saved]
    print(f"labels in the database: {len(saved)} of {len(added)} adds; lost: {len(lost)}")
    met = p95 <= args.target_ms
    print(f"target p95 <= {args.target_ms:.0f} ms: {'met' if met else 'NOT met'}")
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if lost or not met:
        sys.exit(1)


def _wait_for_port(port: int, timeout: float = 60.0) -> None:
    """Until the server answers HTTP (a bare TCP probe makes it log a failed handshake)."""
    import urllib.request

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=1):
                return
        except OSError:
            time.sleep(0.1)
    raise TimeoutError(f"the annotator server did not open port {port}")


if __name__ == "__main__":
    main()
