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

import numpy as np
import viser

from annotate.annotation_scene import AnnotationScene, SceneEntity
from annotate.app.overlay import wxyz
from annotate.app.session import Session
from annotate.app.video import Video
from annotate.db.store import LabelStore
from s3dsg.geometry import Box3D
from s3dsg.serving import (
    serve_until_interrupted,  # at import: Ctrl-C right after the URL prints must land in its try
)

log = logging.getLogger(__name__)

OBJECT_COLOUR = (110, 140, 200)
PERSON_COLOUR = (255, 120, 0)
PATH_COLOUR = (70, 70, 70)
HEAD_RADIUS = 0.1
POINT_SIZE = 0.012
CEILING_SLACK = 0.03  # m: points this close to a ceiling's box count as ceiling
PickCallback = Callable[[int, str], None]  # (viser client id, entity id)


class AnnotatorServer:
    """One scene served to many annotators; `sessions` maps viser client ids to their `Session`."""

    def __init__(self, scene: AnnotationScene, store: LabelStore, host: str = "127.0.0.1", port: int = 8080):
        self.scene = scene
        self.store = store
        self.video = Video.from_trajectory(scene.root, scene.trajectory)
        self.canonicalizer = store.canonicalizer  # the preview shows what the store will save
        self.canonicalizer("sitting on")  # loads lemminflect's tables now, not during someone's first add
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

    def run_until_interrupted(self) -> None:
        """Serve until Ctrl-C, then stop."""
        serve_until_interrupted(self.stop)

    def session(self, client_id: int) -> Session | None:
        with self._sessions_lock:
            return self.sessions.get(client_id)

    def stop(self) -> None:
        with self._sessions_lock:
            sessions = list(self.sessions.values())
        for s in sessions:
            s.close()
        self._sync_pool.shutdown(wait=False, cancel_futures=True)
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


# --- the shared scene ---------------------------------------------------------------------------


def scene_bounds(scene: AnnotationScene) -> tuple[np.ndarray, np.ndarray]:
    if scene.points is not None and len(scene.points):
        return scene.points.min(axis=0).astype(float), scene.points.max(axis=0).astype(float)
    corners = np.concatenate([e.box.corners() for e in scene.entities])
    return corners.min(axis=0), corners.max(axis=0)


def frame_camera(server: viser.ViserServer, scene: AnnotationScene) -> None:
    """Start clients above the scene's south side, looking at its centre."""
    lo, hi = scene_bounds(scene)
    centre = (lo + hi) / 2
    centre[2] = lo[2]
    span = float(np.linalg.norm((hi - lo)[:2])) or 1.0
    server.initial_camera.look_at = centre
    server.initial_camera.position = centre + np.array([0.0, -0.45 * span, 0.7 * span])
    server.initial_camera.up = (0.0, 0.0, 1.0)


def ceiling_mask(scene: AnnotationScene) -> np.ndarray:
    """Which points belong to a ceiling: by instance id where known, else by the ceiling's box."""
    points = scene.points
    ceilings = [e for e in scene.entities if e.class_name == "ceiling"]
    mask = np.zeros(len(points), bool)
    if not ceilings:
        return mask
    if scene.instances is not None and all(e.instance_id is not None for e in ceilings):
        return np.isin(scene.instances, [e.instance_id for e in ceilings])
    for e in ceilings:
        grown = Box3D(center=e.box.center, extent=tuple(x + 2 * CEILING_SLACK for x in e.box.extent),
                      rotation=e.box.rotation)  # fmt: skip
        mask |= grown.contains(points)
    return mask


def add_shared_scene(
    server: viser.ViserServer, scene: AnnotationScene, video: Video | None, on_pick: PickCallback
) -> None:
    """Points (no ceiling: it hides the rooms from above), clickable boxes and people, the camera path."""
    s = server.scene
    if scene.points is not None and len(scene.points):
        keep = ~ceiling_mask(scene)
        colours = scene.colours if scene.colours is not None else np.full_like(scene.points, 170, np.uint8)
        s.add_point_cloud("/cloud", scene.points[keep], colours[keep], point_size=POINT_SIZE,
                          precision="float32")  # fmt: skip
    for e in scene.targets:
        for handle in entity_nodes(s, e):
            handle.on_click(lambda event, eid=e.id: on_pick(event.client_id, eid))
    if video is not None and len(video) > 1:
        centres = video.poses[:, :3, 3]
        s.add_line_segments("/camera/path", np.stack([centres[:-1], centres[1:]], axis=1), PATH_COLOUR,
                            thickness=0.01)  # fmt: skip


def entity_nodes(s: viser.SceneApi, e: SceneEntity) -> list:
    """The clickable nodes of one entity (a box; people add a head sphere) and its text label."""
    colour = PERSON_COLOUR if e.human else OBJECT_COLOUR
    box = s.add_box(f"/entities/{e.id}/box", color=colour, dimensions=e.box.extent, wireframe=True,
                    wxyz=wxyz(e.box.rotation), position=e.box.center)  # fmt: skip
    nodes = [box]
    top = float(e.box.corners()[:, 2].max())
    if e.human:
        nodes.append(s.add_icosphere(f"/entities/{e.id}/head", radius=HEAD_RADIUS, color=colour,
                                     position=e.point))  # fmt: skip
        top = max(top, e.point[2] + HEAD_RADIUS)
    s.add_label(f"/entities/{e.id}/label", e.id, position=(e.box.center[0], e.box.center[1], top + 0.08))
    return nodes
