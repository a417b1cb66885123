"""The run's two rounds: every frame's descriptions are in before any solver step runs."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import pytest

from pipeline.config import RunConfig
from pipeline.reason.perception import FramePerception
from pipeline.run import methods
from pipeline.run.frame import FrameOutcome, Later
from pipeline.run.orchestrate import _perceive_and_reason

FRAMES = 6


class FakeModel:
    """Frames 0-5, each with one person of its own (`person_<frame>`), fused at once."""

    def __init__(self) -> None:
        self.dataset = SimpleNamespace(frames=list(range(FRAMES)))
        self.people_fused = False

    def perceive_frames(self):
        for i in range(FRAMES):
            yield FramePerception(i, [], [SimpleNamespace(node=f"person_{i}", mark=1)])

    def finish_people(self) -> None:
        self.people_fused = True


def test_solver_steps_hear_the_speakers_of_every_frame(monkeypatch) -> None:
    heard: dict[int, frozenset[str]] = {}
    firsts_done: list[int] = []
    lock = threading.Lock()

    def method(model, reasoner, fp, config, people_ready):
        out = FrameOutcome(fp.frame)
        # Even frames describe their person speaking; frame 4 twice as slow to answer.
        out.speaking = {f"person_{fp.frame}": fp.frame % 2 == 0}
        time.sleep(0.05 if fp.frame == 4 else 0.0)
        with lock:
            firsts_done.append(fp.frame)

        def solve(speakers):
            with lock:
                assert len(firsts_done) == FRAMES  # no solver step before every description
            heard[fp.frame] = speakers
            return out

        return Later(out, solve) if fp.frame < 3 else out

    monkeypatch.setitem(methods.METHODS, "reason", method)
    reasoner = SimpleNamespace(waits_on_io=True)
    config = RunConfig(reasoner={"concurrency": 4})
    perceptions, outcomes = _perceive_and_reason(FakeModel(), reasoner, config, progress=False)
    assert len(perceptions) == FRAMES
    assert [o.frame for o in outcomes] == list(range(FRAMES))  # frame order kept
    assert set(heard) == {0, 1, 2}
    assert all(s == {"person_0", "person_2", "person_4"} for s in heard.values())


@pytest.mark.parametrize("failing_round", ["first", "second"])
def test_a_failing_frame_fails_the_run(monkeypatch, failing_round) -> None:
    def method(model, reasoner, fp, config, people_ready):
        if failing_round == "first" and fp.frame == 2:
            raise RuntimeError("frame 2 broke")

        def solve(speakers):
            if fp.frame == 2:
                raise RuntimeError("frame 2 broke")
            return FrameOutcome(fp.frame)

        return Later(FrameOutcome(fp.frame), solve)

    monkeypatch.setitem(methods.METHODS, "reason", method)
    with pytest.raises(RuntimeError, match="frame 2 broke"):
        _perceive_and_reason(FakeModel(), SimpleNamespace(waits_on_io=False), RunConfig(), progress=False)
