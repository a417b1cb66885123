"""Rendering a composed scene: frames (RGB, depth, masks), id tables, point clouds.

The frame codecs are the core's (`s3dsg.codecs`).

Importing this package loads neither pyrender nor OpenCV nor OpenEXR; they load on first use.
It sets `PYOPENGL_PLATFORM=egl` (unless set) so pyrender renders headless.
"""

from __future__ import annotations

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from synth.render.ids import id_tables, instance_to_semantic, semantic_lookup
from synth.render.pointclouds import write_pointclouds
from synth.render.pyrender_scene import RenderScene, build_render_scene
from synth.render.renderer import FrameImages, FrameRenderer

__all__ = [
    "FrameImages",
    "FrameRenderer",
    "RenderScene",
    "build_render_scene",
    "id_tables",
    "instance_to_semantic",
    "semantic_lookup",
    "write_pointclouds",
]
