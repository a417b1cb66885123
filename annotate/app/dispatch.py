"""Where the page's actions run: one thread for every tab, in the order the clicks arrived."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

log = logging.getLogger(__name__)


class ActionQueue:
    """First come, first served, on one worker thread (a one-worker `ThreadPoolExecutor`).

    Why one thread: the GIL runs one action at a time whatever the pool, and viser's own
    pool (32 threads) lets thirty tabs' actions time-slice, so every tab's reply waited for
    nearly every other tab's action, and viser's event loop, which sends the replies, waited
    for the GIL behind them. In arrival order each reply leaves as its action ends (thirty
    annotators adding at the same instant: the first reply after 11-28 ms, then one every ~4 ms,
    instead of nearly all at the burst's end; docs/annotate.md). The cost: an action that waits
    blocks the ones behind it, so nothing slow is queued here (logging in hashes a token for
    about 50 ms and stays on viser's pool).
    """

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="annotate-actions")
        self._closed = False

    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run `fn(*args)` after everything queued before it; a no-op once closed."""
        if self._closed:
            return
        with contextlib.suppress(RuntimeError):  # shut down between the check and the submit
            self._pool.submit(fn, *args).add_done_callback(_log_failure)

    def close(self) -> None:
        """Drop what has not started; the running action ends on its own."""
        self._closed = True
        self._pool.shutdown(wait=False, cancel_futures=True)


def _log_failure(future: Future) -> None:
    # session actions turn their errors into messages (`Guard`); this is for anything else
    if not future.cancelled() and future.exception() is not None:
        log.error("annotator action failed", exc_info=future.exception())
