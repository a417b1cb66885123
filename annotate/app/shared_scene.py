"""The 3D scene every annotator sees (the shared `viser.scene`): the backdrop (points or a TSDF mesh),
clickable boxes, the camera path."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from annotate.annotation_scene import AnnotationScene, SceneEntity
from annotate.app.overlay import wxyz
from annotate.app.video import Video
from annotate.reconstruction import BackdropMesh
from s3dsg.geometry import Box3D
from s3dsg.serving import aim_initial_camera

OBJECT_COLOUR = (110, 140, 200)
PERSON_COLOUR = (255, 120, 0)
PATH_COLOUR = (70, 70, 70)
HEAD_RADIUS = 0.1
POINT_SIZE = 0.012
CEILING_SLACK = 0.03  # m: points this close to a ceiling's box count as ceiling
BACKDROP_NODE = "/backdrop"
PickCallback = Callable[[int, str], None]  # (viser client id, entity id)


def scene_bounds(scene: AnnotationScene) -> tuple[np.ndarray, np.ndarray]:
    if scene.mesh is not None and len(scene.mesh.vertices):
        v = scene.mesh.vertices
        return v.min(axis=0).astype(float), v.max(axis=0).astype(float)
    if scene.points is not None and len(scene.points):
        return scene.points.min(axis=0).astype(float), scene.points.max(axis=0).astype(float)
    corners = np.concatenate([e.box.corners() for e in scene.entities])
    return corners.min(axis=0), corners.max(axis=0)


def frame_camera(server: viser.ViserServer, scene: AnnotationScene) -> None:
    """Start clients above the scene's south side, looking at its centre."""
    aim_initial_camera(server, *scene_bounds(scene), back=0.45, up=0.7)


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
    """The backdrop (no ceiling: it hides the rooms from above), clickable boxes and people, the
    camera path."""
    s = server.scene
    if scene.mesh is not None and len(scene.mesh.triangles):
        add_backdrop_mesh(s, scene.mesh)
    elif scene.points is not None and len(scene.points):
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


def add_backdrop_mesh(s: viser.SceneApi, mesh: BackdropMesh) -> None:
    """The TSDF mesh with its vertex colours, as a GLB (viser's simple mesh takes one colour).

    Its triangles face the side the cameras saw and glTF draws front faces only, so from above
    the ceiling and the walls' outsides are not drawn: the rooms show without hiding a ceiling."""
    import trimesh

    tm = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.triangles, vertex_colors=mesh.colours,
                         process=False)  # fmt: skip
    # shadows from a whole-scene mesh cost every client a shadow pass for nothing
    s.add_mesh_trimesh(BACKDROP_NODE, tm, cast_shadow=False, receive_shadow=False)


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
