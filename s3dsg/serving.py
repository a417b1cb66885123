"""Serving until Ctrl-C, shared by the three viser pages (dataset viewer, annotator, run viewer).

Plain standard library: the core knows nothing of viser; each page hands in its own `stop`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

STOP_TIMEOUT_S = 5.0


def serve_until_interrupted(stop: Callable[[], None], stop_timeout_s: float = STOP_TIMEOUT_S) -> None:
    """Block until Ctrl-C (KeyboardInterrupt), then call `stop`.

    `stop` runs on a helper thread and is waited for at most `stop_timeout_s`: leaving must not
    hang on a browser that never closes its connection."""
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass  # Ctrl-C is how one leaves
    finally:
        stopping = threading.Thread(target=stop, name="stop-server", daemon=True)
        stopping.start()
        stopping.join(timeout=stop_timeout_s)
