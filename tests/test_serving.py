"""`s3dsg.serving.serve_until_interrupted`: Ctrl-C stops the server, and a stop that hangs
does not keep the process from leaving."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

CHILD = """
import sys, time
from s3dsg.serving import serve_until_interrupted

def stop():
    print("stopping", flush=True)
    if sys.argv[1] == "hang":
        time.sleep(60)
    print("stopped", flush=True)

print("serving", flush=True)
serve_until_interrupted(stop, stop_timeout_s=1.0)
print("left", flush=True)
"""


def _default_sigint() -> None:
    # A shell starts background jobs with SIGINT ignored; a child would inherit that.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("mode", ["quick", "hang"])
def test_ctrl_c_stops_and_leaves(mode: str) -> None:
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, mode], stdout=subprocess.PIPE, text=True, preexec_fn=_default_sigint
    )
    assert child.stdout.readline().strip() == "serving"
    time.sleep(0.2)
    child.send_signal(signal.SIGINT)
    start = time.monotonic()
    out, _ = child.communicate(timeout=20)
    assert child.returncode == 0
    lines = out.split()
    assert lines[0] == "stopping" and lines[-1] == "left"
    assert ("stopped" in lines) == (mode == "quick")  # a hanging stop is left behind
    assert time.monotonic() - start < 10


def test_a_new_client_starts_above_the_south_side_looking_at_the_floor_centre() -> None:
    from types import SimpleNamespace

    import numpy as np

    from s3dsg.serving import aim_initial_camera

    server = SimpleNamespace(initial_camera=SimpleNamespace())
    aim_initial_camera(server, np.array([0.0, 0.0, -0.1]), np.array([6.0, 8.0, 2.5]), back=0.6, up=0.8)
    camera = server.initial_camera
    assert np.allclose(camera.look_at, [3.0, 4.0, -0.1])  # the floor's centre; span 10 m
    assert np.allclose(camera.position, [3.0, 4.0 - 6.0, -0.1 + 8.0])
    assert camera.up == (0.0, 0.0, 1.0)
    flat = SimpleNamespace(initial_camera=SimpleNamespace())
    aim_initial_camera(flat, np.zeros(3), np.zeros(3), back=0.5, up=1.0)  # no extent: a 1 m span
    assert np.allclose(flat.initial_camera.position, [0.0, -0.5, 1.0])
