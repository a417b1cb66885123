"""The annotator's viser server: the scene everyone sees, and one `Session` per browser tab.

Static content (points, boxes, people, labels, the camera path) goes to the shared
`viser.scene`; everything an annotator changes (login, choices, highlights, the video's
frame) lives in that client's own `client.gui` and `client.scene`, built in
`on_client_connect`. The server binds 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import viser

from annotate.annotation_scene import AnnotationScene
from annotate.app.dispatch import ActionQueue
from annotate.app.session import Session
from annotate.app.shared_scene import add_shared_scene, frame_camera
from annotate.app.video import Video
from annotate.db.store import LabelStore
from s3dsg.serving import (
    serve_until_interrupted,  # at import: Ctrl-C right after the URL prints must land in its try
)

log = logging.getLogger(__name__)


class AnnotatorServer:
    """One scene served to many annotators; `sessions` maps viser client ids to their `Session`."""

    def __init__(self, scene: AnnotationScene, store: LabelStore, host: str = "127.0.0.1", port: int = 8080):
        self.scene = scene
        self.store = store
        self.video = Video.from_trajectory(scene.root, scene.trajectory)
        self.canonicalizer = store.canonicalizer  # the preview shows what the store will save
        self.canonicalizer("sitting on")  # loads lemminflect's tables now, not during someone's first add
        self.actions = ActionQueue()
        self.sessions: dict[int, Session] = {}
        self._sessions_lock = threading.Lock()
        self._sync_pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="annotate-sync")
        self.viser = viser.ViserServer(host=host, port=port, verbose=False)
        self.viser.gui.configure_theme(control_width="large", show_share_button=False)
        self.viser.scene.set_up_direction("+z")
        frame_camera(self.viser, scene)
        add_shared_scene(self.viser, scene, self.video, self._on_pick)
        self.viser.on_client_connect(self._connect)
        self.viser.on_client_disconnect(self._disconnect)

    # --- what tests and the CLI use ---------------------------------------------------------

    @property
    def host(self) -> str:
        return self.viser.get_host()

    @property
    def port(self) -> int:
        return self.viser.get_port()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def get_clients(self) -> dict[int, viser.ClientHandle]:
        return self.viser.get_clients()

    def run_until_interrupted(self, ready: Callable[[], None] | None = None) -> None:
        """Serve until Ctrl-C, then stop; `ready` (the URL's line) runs inside the Ctrl-C guard."""
        serve_until_interrupted(self.stop, ready=ready)

    def session(self, client_id: int) -> Session | None:
        with self._sessions_lock:
            return self.sessions.get(client_id)

    def stop(self) -> None:
        with self._sessions_lock:
            sessions = list(self.sessions.values())
        for s in sessions:
            s.close()
        self._sync_pool.shutdown(wait=False, cancel_futures=True)
        self.actions.close()
        self.viser.stop()

    # --- clients ----------------------------------------------------------------------------

    def _connect(self, client: viser.ClientHandle) -> None:
        session = Session(self, client)
        with self._sessions_lock:
            self.sessions[client.client_id] = session
        session.start()  # may wait on the browser (kept login): outside the lock

    def sync_other_tabs(self, session: Session) -> None:
        """Refresh the annotator's other open pages after `session` saved something.

        On a worker thread: `session` holds its own lock here, and waiting on another
        session's lock from inside it could deadlock two tabs saving at once.
        """
        with self._sessions_lock:
            others = [
                s for s in self.sessions.values() if s is not session and s.annotator == session.annotator
            ]
        for other in others:
            self._sync_pool.submit(other.sync)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._sessions_lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def _on_pick(self, client_id: int, entity_id: str) -> None:
        session = self.session(client_id)
        if session is not None:  # a click can race a disconnect
            session.pick(entity_id)


def serve_annotator(
    scene: AnnotationScene, store: LabelStore, host: str = "127.0.0.1", port: int = 8080, block: bool = True
) -> AnnotatorServer:
    """Serve the annotation page for `scene`; with `block`, until interrupted, else return the server."""
    store.register_scene(scene)  # labels are checked against this entity table
    server = AnnotatorServer(scene, store, host=host, port=port)
    if block:
        server.run_until_interrupted()
    return server
