"""The annotator's action queue: one thread, arrival order, and the page's clicks go through it."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

from serve_fixture import serve_fixture_scene, wait_until
from viser_probe import BackgroundLoop, ProbeClient

from annotate.app.dispatch import ActionQueue


def test_runs_in_arrival_order_on_one_thread() -> None:
    queue, seen, threads = ActionQueue(), [], set()
    done = threading.Event()

    def act(k: int) -> None:
        time.sleep(0.001 if k % 2 else 0.0)  # uneven work must not reorder them
        seen.append(k)
        threads.add(threading.current_thread().name)
        if k == 49:
            done.set()

    for k in range(50):
        queue.submit(act, k)
    assert done.wait(10)
    queue.close()
    assert seen == list(range(50))
    assert len(threads) == 1 and next(iter(threads)).startswith("annotate-actions")


def test_a_failing_action_is_logged_and_the_queue_goes_on(caplog) -> None:
    queue, ran = ActionQueue(), threading.Event()

    def fail() -> None:
        raise ValueError("boom")

    with caplog.at_level(logging.ERROR, logger="annotate.app.dispatch"):
        queue.submit(fail)
        queue.submit(ran.set)
        assert ran.wait(5)
        wait_until(lambda: any("annotator action failed" in r.message for r in caplog.records))
    queue.close()


def test_nothing_runs_after_close() -> None:
    queue, ran = ActionQueue(), threading.Event()
    queue.close()
    queue.submit(ran.set)  # no error: a click can arrive while the server stops
    assert not ran.wait(0.2)


def test_the_pages_choices_run_on_the_queue(tmp_path: Path) -> None:
    server, _store, tokens = serve_fixture_scene(tmp_path)
    loop = BackgroundLoop()
    client = ProbeClient(server.url)
    try:
        loop.run(client.connect())
        wait_until(lambda: server.sessions)
        session = next(iter(server.sessions.values()))
        wait_until(session.ready.is_set)
        assert session.login("alice", tokens["alice"])
        person = session.scene.humans[0].id
        loop.run(client.set_value("person", person))
        wait_until(lambda: session.person == person)
        target = next(e.id for e in session.scene.targets if e.id != person)
        calls: list[str] = []
        original = session.choose_target

        def recording(entity_id: str | None) -> None:
            calls.append(threading.current_thread().name)
            original(entity_id)

        session.choose_target = recording  # the page's target list calls the session's method
        option = next(k for k, v in session.choice.targets.items() if v == target)
        loop.run(client.set_value("target", option))
        wait_until(lambda: session.target == target and calls)
        assert calls[0].startswith("annotate-actions")
    finally:
        loop.run(client.close())
        loop.stop()
        server.stop()


def test_a_palette_command_runs_on_the_queue(tmp_path: Path) -> None:
    """A shortcut triggered from the command palette goes through the same queue as a click."""
    server, _store, tokens = serve_fixture_scene(tmp_path)
    loop = BackgroundLoop()
    client = ProbeClient(server.url)
    try:
        loop.run(client.connect())
        wait_until(lambda: server.sessions)
        session = next(iter(server.sessions.values()))
        wait_until(session.ready.is_set)
        assert session.login("alice", tokens["alice"])
        calls: list[str] = []
        session.shortcuts.do["Undo"] = lambda: calls.append(threading.current_thread().name)
        session.shortcuts.remove()  # the commands take their callbacks when they are made
        session.shortcuts.add()
        command = next(c for c in session.shortcuts._commands if c.label == "Undo")
        loop.run(client.send(type="CommandTriggerMessage", uuid=command._impl.uuid))
        wait_until(lambda: calls)
        assert calls[0].startswith("annotate-actions")
    finally:
        loop.run(client.close())
        loop.stop()
        server.stop()
