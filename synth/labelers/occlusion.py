"""The `occlusion` labeler: how much of each instance is visible and how much is in the image
(Unity's OcclusionLabeler metric: percentVisible, percentInFrame, visibilityInFrame).

An instance's unoccluded silhouette is the instance drawn alone. Per frame, the measured
instances whose bounds meet the view (people by default, `labelers.occlusion_of = "all"` for
every instance) are drawn without the rest of the scene (pyrender's segmentation pass skips
nodes outside its colour map) from the frame's camera, several in one pass when their
projected bounds do not overlap: an instance's pixels there are `unoccluded_in_frame`. Only
when that silhouette touches the image border can part of it lie outside; then a second pass
draws it alone through a camera with the same centre and `ZOOM_OUT` times the field of view
(at 1/ZOOM_OUT of the resolution), and the share of its pixels inside the image's rectangle
is `percent_in_frame` (1 otherwise, exactly). A silhouette reaching beyond even that
view is clipped there, which overstates `percent_in_frame`. Then, with `visible` the instance
mask's pixels:

    visibility_in_frame = visible / unoccluded_in_frame
    percent_visible     = visibility_in_frame * percent_in_frame

Instances whose silhouette has no pixel in the image are left out.
"""

from __future__ import annotations

import numpy as np

from s3dsg.dataset import FileEntry
from s3dsg.labels import OCCLUSION, InstanceOcclusion, OcclusionFile
from synth.labelers.base import LabelerEntry, LabelFile

ZOOM_OUT = 3.0
DIGITS = 6

Rect = tuple[float, float, float, float]  # u0, v0, u1, v1 in pixels, unclipped
_EVERYWHERE: Rect = (-np.inf, -np.inf, np.inf, np.inf)


def _overlap(a: Rect, b: Rect) -> bool:
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def group_apart(rects: list[Rect]) -> list[list[int]]:
    """Indices of `rects` in groups whose rectangles do not overlap (first fit, in order)."""
    groups: list[list[int]] = []
    for i, rect in enumerate(rects):
        for group in groups:
            if not any(_overlap(rect, rects[j]) for j in group):
                group.append(i)
                break
        else:
            groups.append([i])
    return groups


class OcclusionLabeler:
    """Unity's occlusion metric for people (or every instance), from passes that draw them alone.

    Instances whose projected bounds do not overlap cannot cover one another's pixels, so one
    pass draws several of them at once, each in its own colour: with people seldom in front of
    each other, a frame usually takes one pass however many people it shows."""

    name = "occlusion"

    def __init__(self, scene, renderer, options: object = None) -> None:
        self.renderer = renderer
        which = getattr(options, "occlusion_of", "people")
        entities = scene.record.humans if which == "people" else (*scene.record.objects, *scene.record.humans)
        nodes = renderer.scene.nodes
        self.measured = sorted((e.instance_id, e.id) for e in entities if e.id in nodes)
        self.passes = 0  # extra render passes, for the cost figures

    def _rect(self, entity_id: str, camera_to_world: np.ndarray) -> Rect:
        """Pixel bounds of the entity's mesh bounds' projection (everywhere if they reach behind)."""
        from synth.render.pyrender_scene import Z_NEAR
        from synth.render.renderer import box_corners

        pose = np.asarray(camera_to_world, dtype=np.float64)
        cam = (box_corners(self.renderer.scene, entity_id, 0.0) - pose[:3, 3]) @ pose[:3, :3]
        if (cam[:, 2] <= Z_NEAR).any():
            return _EVERYWHERE
        k = self.renderer.intrinsics
        u, v = k.fx * cam[:, 0] / cam[:, 2] + k.cx, k.fy * cam[:, 1] / cam[:, 2] + k.cy
        return float(u.min()) - 1, float(v.min()) - 1, float(u.max()) + 1, float(v.max()) + 1

    def _alone(self, entity_ids: list[str]) -> dict[str, np.ndarray]:
        """Boolean silhouette of each entity, drawn without the rest of the scene in one pass."""
        import pyrender

        from synth.render.pyrender_scene import decode_instance, instance_color
        from synth.render.renderer import COLOUR_ONLY

        rs = self.renderer.scene
        colors = {node: instance_color(i + 1) for i, eid in enumerate(entity_ids) for node in rs.nodes[eid]}
        seg, _ = self.renderer.renderer.render(rs.scene, pyrender.RenderFlags.SEG | COLOUR_ONLY, colors)
        self.passes += 1
        drawn = decode_instance(seg)
        return {eid: drawn == i + 1 for i, eid in enumerate(entity_ids)}

    def _wide(self, entity_ids: list[str]) -> dict[str, np.ndarray]:
        """The silhouettes through a camera with the same centre and ZOOM_OUT times the view."""
        camera = self.renderer.scene.camera_node.camera
        saved = camera.fx, camera.fy
        camera.fx, camera.fy = saved[0] / ZOOM_OUT, saved[1] / ZOOM_OUT
        try:
            return self._alone(entity_ids)
        finally:
            camera.fx, camera.fy = saved

    def _in_frame_share(self, wide: np.ndarray) -> float:
        """Share of a wide-view silhouette inside the image's rectangle."""
        total = int(wide.sum())
        if total == 0:
            return 1.0
        k = self.renderer.intrinsics
        # The wide view keeps the principal point: pixel u' sees the ray of u = cx + ZOOM_OUT (u' - cx).
        u = k.cx + ZOOM_OUT * (np.arange(k.width) - k.cx)
        v = k.cy + ZOOM_OUT * (np.arange(k.height) - k.cy)
        inside_u = (u >= -0.5) & (u < k.width - 0.5)
        inside_v = (v >= -0.5) & (v < k.height - 0.5)
        return int(wide[np.ix_(inside_v, inside_u)].sum()) / total

    def frame_occlusion(self, frame: int, camera_to_world: np.ndarray, instance: np.ndarray) -> OcclusionFile:
        counts = np.bincount(instance.ravel(), minlength=65536)
        seen = [(iid, eid) for iid, eid in self.measured if self.renderer.may_see(eid, camera_to_world, 0.0)]
        rects = [self._rect(eid, camera_to_world) for _, eid in seen]
        groups = group_apart(rects)
        alone: dict[str, np.ndarray] = {}
        for group in groups:
            alone |= self._alone([seen[i][1] for i in group])
        border = {
            eid for eid, m in alone.items() if m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any()
        }
        in_frame_share = {eid: 1.0 for eid in alone}
        for group in groups:
            cut = [seen[i][1] for i in group if seen[i][1] in border]
            if cut:
                in_frame_share |= {eid: self._in_frame_share(m) for eid, m in self._wide(cut).items()}
        out = []
        for iid, eid in seen:
            in_frame = int(alone[eid].sum())
            if in_frame == 0:
                continue
            visible = int(counts[iid])
            # The instance mask is another pass's: visible <= in_frame but for edge rounding.
            visibility = min(1.0, visible / in_frame)
            percent_in_frame = in_frame_share[eid]
            out.append(
                InstanceOcclusion(
                    instance_id=iid,
                    visible_pixels=visible,
                    unoccluded_in_frame_pixels=in_frame,
                    percent_visible=round(visibility * percent_in_frame, DIGITS),
                    percent_in_frame=round(percent_in_frame, DIGITS),
                    visibility_in_frame=round(visibility, DIGITS),
                )
            )
        return OcclusionFile(frame=frame, instances=out)

    def label(self, frame: int, camera_to_world: np.ndarray, images) -> list[LabelFile]:
        model = self.frame_occlusion(frame, camera_to_world, images.instance)
        return [LabelFile(OCCLUSION.format(frame=frame), model=model)]


def manifest_entries(frames: int) -> list[FileEntry]:
    return [
        FileEntry(
            path=OCCLUSION, kind="label_occlusion", count=frames, units="pixels, fractions 0-1",
            meaning="OcclusionFile: per measured instance in view, its visible pixels, its pixels drawn "
            "alone, percent_visible, percent_in_frame, visibility_in_frame (Unity's occlusion metric)",
            convention="people only unless labelers.occlusion_of = 'all'",
        )
    ]  # fmt: skip


ENTRY = LabelerEntry(make=OcclusionLabeler, manifest=manifest_entries, per_frame=(OCCLUSION,))
