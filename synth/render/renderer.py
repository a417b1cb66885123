"""Render frames: colour, depth, instance and semantic masks from one pyrender scene.

One `pyrender.OffscreenRenderer` serves the whole process (a second one fails on EGL here);
`FrameRenderer`s share it. A frame is two passes: the lit, multisampled colour pass and one
flat segmentation pass whose colours encode instance ids; the semantic mask follows by table
lookup, and depth comes with the segmentation pass, sampled at pixel centres like the masks.
With the sun's shadows on (`RenderScene.sun_shadows`), only the colour pass draws them.
Speakers' faces are re-posed per frame from their tracks.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from s3dsg.camera import CameraIntrinsics, convert_camera_axes
from s3dsg.mesh import MeshData
from s3dsg.scene import SceneRecord
from synth.render.ids import instance_to_semantic
from synth.render.pyrender_scene import (
    Z_NEAR,
    RenderScene,
    build_render_scene,
    decode_instance,
    node_frame_parts,
    swap_entity_parts,
)

_OFFSCREEN = None  # the process's one pyrender.OffscreenRenderer
FACE_MARGIN_M = 0.1  # what a face may move beyond the still body's bounds (a jaw moves ~2 cm)
CULL_MARGIN_M = 0.05  # metres an entity's bounds grow before the frame leaves it out as unseen


@dataclass
class FrameImages:
    """One frame: rgb HxWx3 uint8; depth HxW float32 metres (0: no surface); masks HxW uint16.

    With a sensor randomizer on, `depth` is the sensor's and `depth_clean` the renderer's
    exact depth; `jpeg_quality` is the quality drawn for the frame (None: the default)."""

    rgb: np.ndarray
    depth: np.ndarray
    instance: np.ndarray
    semantic: np.ndarray
    depth_clean: np.ndarray | None = None
    jpeg_quality: int | None = None


def offscreen_renderer(width: int, height: int):
    """The process's offscreen renderer, made on first use and resized as asked."""
    global _OFFSCREEN
    import pyrender

    if _OFFSCREEN is None:
        _OFFSCREEN = pyrender.OffscreenRenderer(width, height)
        _hook_sun(_OFFSCREEN._renderer)
        _hook_colour_only(_OFFSCREEN._renderer)
    else:
        _OFFSCREEN.viewport_width, _OFFSCREEN.viewport_height = width, height
    return _OFFSCREEN


COLOUR_ONLY = 1 << 24  # a render flag of ours (pyrender's own end at SEG = 8192): no depth read back


def _hook_colour_only(renderer) -> None:
    """Let a render call skip the depth buffer: with `COLOUR_ONLY` in its flags, pyrender's
    read-back returns (colour, None) without reading and linearising depth (~8 ms a pass at
    640x480 on llvmpipe), for the passes whose depth nobody reads (the colour pass, occlusion's
    silhouettes). The colour bytes are pyrender's own: the same blit, read and flip.

    Relies on pyrender 0.1.45's `Renderer._read_main_framebuffer(scene, flags)`, which every
    offscreen render call ends with, its framebuffers `_main_fb_ms` / `_main_fb` and
    `_main_fb_dims`."""
    from OpenGL.GL import (
        GL_COLOR_BUFFER_BIT,
        GL_DRAW_FRAMEBUFFER,
        GL_LINEAR,
        GL_READ_FRAMEBUFFER,
        GL_RGB,
        GL_UNSIGNED_BYTE,
        glBindFramebuffer,
        glBlitFramebuffer,
        glReadPixels,
    )
    from pyrender import RenderFlags

    read_back = renderer._read_main_framebuffer
    passed_on = RenderFlags.RGBA | RenderFlags.DEPTH_ONLY  # pyrender's own read-back for these

    def colour_only(scene, flags):
        if not flags & COLOUR_ONLY or flags & passed_on:
            return read_back(scene, flags)
        width, height = renderer._main_fb_dims
        glBindFramebuffer(GL_READ_FRAMEBUFFER, renderer._main_fb_ms)
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, renderer._main_fb)
        glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL_COLOR_BUFFER_BIT, GL_LINEAR)
        glBindFramebuffer(GL_READ_FRAMEBUFFER, renderer._main_fb)
        buffer = glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE)
        colour = np.flip(np.frombuffer(buffer, dtype=np.uint8).reshape((height, width, 3)), axis=0)
        return colour, None

    renderer._read_main_framebuffer = colour_only


def _hook_sun(renderer) -> None:
    """Teach a pyrender renderer three things about the sun it has no switch for: it hides the
    scene's `casts_no_shadow` meshes (window glass, see `pyrender_scene.LIGHT_PASSING_MATERIALS`)
    while it draws a shadow map, so sunlight passes the panes (the colour and segmentation
    passes still draw them); it draws no map again for a light in the scene's
    `shadow_maps_drawn` (see `FrameRenderer.draw_shadow_maps`); and while it binds a mesh
    node's lights it names the node to the scene (`lit_node`), which then lists only the beams
    that reach it (`pyrender_scene.beams_reaching`). It notes the scene it last rendered
    (`s3dsg_last_scene`, a weak reference): rendering another scene drops this one's maps.

    Relies on pyrender 0.1.45's `Renderer._update_context(scene, flags)`, which every render
    call begins with and which deletes the shadow textures of lights not in `scene`, and
    `Renderer._shadow_mapping_pass(scene, light_node, flags)`, which skips meshes whose
    `is_visible` is False, and `Renderer._bind_lighting(scene, program, node, flags)`, which
    reads the scene's `light_nodes` and `spot_light_nodes`."""
    update_context = renderer._update_context
    draw_shadow_map = renderer._shadow_mapping_pass
    bind_lighting = renderer._bind_lighting

    def naming_the_node(scene, program, node, flags):
        if not hasattr(scene, "lit_node"):
            return bind_lighting(scene, program, node, flags)
        scene.lit_node = node
        try:
            return bind_lighting(scene, program, node, flags)
        finally:
            scene.lit_node = None

    def noting_the_scene(scene, flags):
        renderer.s3dsg_last_scene = weakref.ref(scene)
        return update_context(scene, flags)

    def once_without_glass(scene, light_node, flags):
        drawn = getattr(scene, "shadow_maps_drawn", None)
        if drawn is not None and light_node in drawn:
            return None
        hidden = [n.mesh for n in getattr(scene, "casts_no_shadow", ()) if n.mesh.is_visible]
        for mesh in hidden:
            mesh.is_visible = False
        try:
            return draw_shadow_map(scene, light_node, flags)
        finally:
            for mesh in hidden:
                mesh.is_visible = True
            if drawn is not None:
                drawn.add(light_node)

    renderer._update_context = noting_the_scene
    renderer._shadow_mapping_pass = once_without_glass
    renderer._bind_lighting = naming_the_node


def box_corners(rs: RenderScene, entity_id: str, margin: float) -> np.ndarray:
    """(8, 3) world corners of the bounds of an entity's shown meshes, grown by `margin`."""
    lower, upper = rs.part_bounds(entity_id)
    lower, upper = lower - margin, upper + margin
    local = np.array(
        [[x, y, z] for x in (lower[0], upper[0]) for y in (lower[1], upper[1]) for z in (lower[2], upper[2])]
    )
    pose = rs.node_poses[entity_id]
    return local @ pose[:3, :3].T + pose[:3, 3]


def box_may_be_visible(corners: np.ndarray, camera_to_world: np.ndarray, k: CameraIntrinsics) -> bool:
    """Frustum test in OpenCV camera axes, a pixel of slack at each edge: False when every corner
    lies outside one of the near, left, right, top or bottom planes."""
    pose = np.asarray(camera_to_world, dtype=np.float64)
    x, y, z = ((corners - pose[:3, 3]) @ pose[:3, :3]).T
    outside = (
        z < Z_NEAR,
        k.fx * x + (k.cx + 1.0) * z < 0,  # left of u = -1
        (k.width + 1.0 - k.cx) * z - k.fx * x < 0,  # right of u = width + 1
        k.fy * y + (k.cy + 1.0) * z < 0,
        (k.height + 1.0 - k.cy) * z - k.fy * y < 0,
    )
    return not any(side.all() for side in outside)


@dataclass
class _Speaker:
    body: object  # synth.people.place.PlacedBody
    faces: dict[int, dict[str, float]]  # frame -> facial actions
    still: dict[str, float]  # the face the composed meshes show


def animated_people(record: SceneRecord, bodies: Mapping[str, object]) -> dict[str, _Speaker]:
    """People whose face moves over the track (speakers) and whose posed body is at hand."""
    out = {}
    for person in record.humans:
        faces = {f.frame: dict(f.facial_actions) for f in person.track}
        if person.id not in bodies or len({tuple(sorted(f.items())) for f in faces.values()}) < 2:
            continue
        body = bodies[person.id]
        out[person.id] = _Speaker(body, faces, dict(getattr(body, "facial_actions", {}) or {}))
    return out


class FrameRenderer:
    """Renders frames of one scene; reuse it for every frame of the process."""

    def __init__(
        self,
        record: SceneRecord,
        geometry: Mapping[str, list[MeshData]],
        textures: Mapping[str, np.ndarray],
        intrinsics: CameraIntrinsics,
        semantic_lookup: np.ndarray,
        bodies: Mapping[str, object] | None = None,
        lighting=None,
    ) -> None:
        self.intrinsics = intrinsics
        self.scene = build_render_scene(record, geometry, textures, intrinsics, lighting)
        self.lookup = semantic_lookup
        self.speakers = animated_people(record, bodies or {})
        self.shown = {pid: s.still for pid, s in self.speakers.items()}
        self.renderer = offscreen_renderer(intrinsics.width, intrinsics.height)
        self.render_seconds = 0.0  # bare pyrender render calls, both passes
        self.face_seconds = 0.0

    def set_frame(self, frame: int, camera_to_world: np.ndarray | None = None) -> None:
        """Pose every speaker's face as recorded for `frame` (the still face where none is).

        Given the camera, speakers wholly out of its view keep whatever face they show: they
        draw no pixel either way, so the frame is the same whatever was rendered before. On
        this thread on purpose: re-posing on a helper thread makes the two fight over the GIL,
        which pyrender's many small GL calls give up and take back, and costs more."""
        start = time.perf_counter()
        self.renderer._platform.make_current()  # faces may be rewritten in the GL buffers in place
        for pid, speaker in self.speakers.items():
            facial = speaker.faces.get(frame, speaker.still)
            if facial == self.shown[pid]:
                continue
            if camera_to_world is not None and not self.may_see(pid, camera_to_world):
                continue
            self._show_face(pid, facial)
        self.face_seconds += time.perf_counter() - start

    def _show_face(self, pid: str, facial: dict[str, float]) -> None:
        from synth.people.face import face_parts

        parts = node_frame_parts(self.scene, pid, face_parts(self.speakers[pid].body, facial))
        swap_entity_parts(self.scene, pid, parts)
        self.shown[pid] = facial

    def draw_shadow_maps(self) -> None:
        """Draw the sun's shadow maps from the still meshes (every speaker's still face), unless
        they are drawn and no other scene was rendered since. Every colour pass reuses them, so
        the sun's shadows cost one draw per scene, not per frame, and a frame's shadows do not
        depend on the frames rendered before it. The price: a speaker's moving jaw keeps its
        still face's shadow (a centimetre or two of it)."""
        import pyrender

        rs = self.scene
        last = getattr(self.renderer._renderer, "s3dsg_last_scene", None)
        if rs.scene.shadow_maps_drawn and last is not None and last() is rs.scene:
            return
        rs.scene.shadow_maps_drawn.clear()
        self.renderer._platform.make_current()
        shown = dict(self.shown)
        moved = [pid for pid, s in self.speakers.items() if shown[pid] != s.still]
        for pid in moved:
            self._show_face(pid, self.speakers[pid].still)
        # the picture is dropped
        self.renderer.render(rs.scene, pyrender.RenderFlags.SHADOWS_SPOT | COLOUR_ONLY)
        for pid in moved:
            self._show_face(pid, shown[pid])

    def may_see(self, entity_id: str, camera_to_world: np.ndarray, margin: float = FACE_MARGIN_M) -> bool:
        """False only when the entity's bounds (grown by `margin`) lie wholly outside the view."""
        corners = box_corners(self.scene, entity_id, margin)
        return box_may_be_visible(corners, camera_to_world, self.intrinsics)

    def hide_out_of_view(self, camera_to_world: np.ndarray) -> list:
        """Hide the meshes of every entity wholly outside the view (its bounds grown by
        CULL_MARGIN_M) and return them, for the caller to show again after its passes.

        pyrender draws every visible mesh, each with its own calls, so a home's many small
        things cost every frame though the camera sees one room. A mesh wholly outside the
        frustum draws no fragment, so the frame is the same bytes without it. The sun's shadow
        maps are drawn before this, from every mesh, as they were."""
        hidden = []
        for entity_id, nodes in self.scene.nodes.items():
            if self.may_see(entity_id, camera_to_world, margin=CULL_MARGIN_M):
                continue
            for node in nodes:
                if node.mesh.is_visible:
                    node.mesh.is_visible = False
                    hidden.append(node.mesh)
        return hidden

    def render(self, camera_to_world: np.ndarray) -> FrameImages:
        """Render the current scene from a camera-to-world pose in OpenCV camera axes."""
        import pyrender

        rs = self.scene
        rs.scene.set_pose(rs.camera_node, convert_camera_axes(camera_to_world, "opencv", "opengl"))
        start = time.perf_counter()
        if rs.sun_shadows:
            self.draw_shadow_maps()
        # Shadows in the colour pass only: pyrender draws no shadow maps for the SEG pass, and
        # the masks and depth come from that one, so they are the same with and without.
        colour_flags = pyrender.RenderFlags.SHADOWS_SPOT if rs.sun_shadows else pyrender.RenderFlags.NONE
        hidden = self.hide_out_of_view(camera_to_world)
        try:
            rgb, _ = self.renderer.render(rs.scene, colour_flags | COLOUR_ONLY)
            # Depth from the segmentation pass: drawn without multisampling, it is sampled at pixel
            # centres like the masks, while the colour pass's depth is one off-centre MSAA sample.
            seg, depth = self.renderer.render(rs.scene, pyrender.RenderFlags.SEG, rs.seg_colors)
        finally:
            for mesh in hidden:
                mesh.is_visible = True
        self.render_seconds += time.perf_counter() - start
        instance = decode_instance(seg)
        return FrameImages(
            rgb=np.ascontiguousarray(rgb),
            depth=np.ascontiguousarray(depth, dtype=np.float32),
            instance=instance,
            semantic=instance_to_semantic(instance, self.lookup),
        )

    def render_frame(self, frame: int, camera_to_world: np.ndarray) -> FrameImages:
        """Frame `frame`: faces as recorded for it, seen from `camera_to_world` (OpenCV axes)."""
        self.set_frame(frame, camera_to_world)
        return self.render(camera_to_world)
