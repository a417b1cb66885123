"""Export to ConceptGraphs' Replica layout (the NICE-SLAM renders of Replica).

`exports/replica/` is the ConceptGraphs `basedir`; the sequence folder is the scene id:

    <out>/<scene_id>/results/frame%06d.jpg   colour (our JPEG bytes, unchanged)
    <out>/<scene_id>/results/depth%06d.png   uint16, value = depth in metres x 6553.5 (0 = none)
    <out>/<scene_id>/traj.txt                one row of 16 floats per frame: the row-major 4x4
                                             camera-to-world pose, OpenCV camera axes, our world
    <out>/<scene_id>/replica.yaml            the dataconfig (dataset_name: replica, camera_params)
    <out>/<scene_id>/gsa_detections_gt/frame%06d.pkl.gz   ground-truth "detections"
    <out>/<scene_id>/gsa_classes_gt.json     the class names the detections' class_id index

Load with `get_dataset(dataconfig=<out>/<scene_id>/replica.yaml, basedir=<out>,
sequence=<scene_id>, ...)` and run the mapper with `gsa_variant=gt`. Frame files are numbered
by our frame numbers, so natsorted globs keep trajectory order. Depth beyond 65535 / 6553.5 =
10.0 m cannot be stored at this scale and is written as 0 (no surface).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from s3dsg.codecs import encode_png, read_depth, read_image
from synth.exports.common import (
    Dataset,
    Writer,
    gzip_bytes,
    instance_masks,
    load_dataset,
    mask_box,
    portable_pickle,
)

PNG_DEPTH_SCALE = 6553.5
VARIANT = "gt"
DATACONFIG = "replica.yaml"

README = """# Replica layout (ConceptGraphs / NICE-SLAM)

Written by `s3dsg` from the rendered dataset two folders up. This folder is ConceptGraphs'
`basedir`; the sequence is `{scene_id}`:

    get_dataset(dataconfig="{scene_id}/{dataconfig}", basedir=<this folder>, sequence="{scene_id}", ...)
    # mapping from the ground-truth detections: gsa_variant=gt (folder gsa_detections_gt)

- `{scene_id}/results/frame%06d.jpg`: colour, sRGB JPEG (the dataset's own bytes).
- `{scene_id}/results/depth%06d.png`: depth, uint16; metres = value / 6553.5; 0 = no surface
  or beyond 10.0 m (65535 / 6553.5); z-distance along the camera's forward axis.
- `{scene_id}/traj.txt`: one line per frame, 16 floats: the row-major 4x4 camera-to-world
  pose; OpenCV camera axes (x right, y down, z forward); world right-handed, Z up, metres.
- `{scene_id}/{dataconfig}`: `dataset_name: replica` and `camera_params` (pinhole, pixels,
  OpenCV pixel centres; `png_depth_scale: 6553.5`, `crop_edge: 0`).
- `{scene_id}/gsa_detections_gt/frame%06d.pkl.gz`: a gzip pickle per frame with `xyxy`
  (N,4 float32: x_min, y_min, x_max, y_max in pixels, inclusive), `confidence` (N float32,
  1.0), `class_id` (N int64, index into `classes`), `mask` (N,H,W bool), `classes`,
  `image_crops` ([]), `image_feats` and `text_feats` ((N,0) float32: present, empty).
- `{scene_id}/gsa_classes_gt.json`: the class names (the semantic classes without `none`,
  by index).

Detections are one per instance visible in the frame, by ascending instance id. The pickles
name only `numpy.frombuffer`, `numpy.array` and `numpy.reshape`, so NumPy 1.x and 2.x load
them. Files carry the dataset's frame numbers; natsorted globs give trajectory order.
"""


def export_replica(dataset_root: Path, out_dir: Path) -> None:
    """Write the dataset at `dataset_root` in ConceptGraphs' Replica layout under `out_dir`."""
    ds = load_dataset(dataset_root)
    out = Writer(out_dir)
    seq = ds.scene_id
    classes = ds.class_names()
    position = {index: i for i, index in enumerate(ds.class_indices())}
    class_of = {iid: position.get(e.semantic_index, -1) for iid, e in ds.by_instance.items()}
    for frame in ds.frames:
        out.copy(f"{seq}/results/frame{frame:06d}.jpg", ds.path("rgb", frame))
        out.bytes(
            f"{seq}/results/depth{frame:06d}.png",
            encode_png(replica_depth(read_depth(ds.path("depth", frame)))),
        )
        detections = gt_detections(read_image(ds.path("instance", frame)), class_of, classes)
        out.bytes(
            f"{seq}/gsa_detections_{VARIANT}/frame{frame:06d}.pkl.gz", gzip_bytes(portable_pickle(detections))
        )
    out.text(f"{seq}/traj.txt", "".join(_traj_line(p) for p in ds.poses))
    out.text(f"{seq}/{DATACONFIG}", dataconfig_yaml(ds))
    out.json(f"{seq}/gsa_classes_{VARIANT}.json", classes)
    out.text("README.md", README.format(scene_id=seq, dataconfig=DATACONFIG))
    out.prune([f"{seq}/results/frame*.jpg", f"{seq}/results/depth*.png", f"{seq}/gsa_detections_{VARIANT}/*"])


def replica_depth(depth: np.ndarray) -> np.ndarray:
    """Metres to uint16 at 6553.5 per metre, rounded; unrepresentable or invalid depth is 0."""
    value = np.rint(np.asarray(depth, np.float64) * PNG_DEPTH_SCALE)
    value[~np.isfinite(value) | (value > 65535) | (value < 0)] = 0
    return value.astype(np.uint16)


def gt_detections(instance: np.ndarray, class_of: dict[int, int], classes: list[str]) -> dict[str, object]:
    """ConceptGraphs' detection dict for one frame: one detection per visible instance."""
    ids, masks = [], []
    for iid, mask in instance_masks(instance):
        ids.append(iid)
        masks.append(mask)
    n = len(ids)
    h, w = instance.shape
    return {
        "xyxy": np.array([mask_box(m) for m in masks], np.float32).reshape(n, 4),
        "confidence": np.ones(n, np.float32),
        "class_id": np.array([class_of.get(i, -1) for i in ids], np.int64),
        "mask": np.array(masks, bool).reshape(n, h, w),
        "classes": list(classes),
        "image_crops": [],
        # Feature keys present, empty where we compute none (no CLIP here).
        "image_feats": np.zeros((n, 0), np.float32),
        "text_feats": np.zeros((n, 0), np.float32),
    }


def dataconfig_yaml(ds: Dataset) -> str:
    import yaml

    k = ds.intrinsics
    config = {
        "dataset_name": "replica",
        "camera_params": {
            "image_height": k.height,
            "image_width": k.width,
            "fx": float(k.fx),
            "fy": float(k.fy),
            "cx": float(k.cx),
            "cy": float(k.cy),
            "png_depth_scale": PNG_DEPTH_SCALE,
            "crop_edge": 0,
        },
    }
    return yaml.safe_dump(config, sort_keys=True, default_flow_style=False)


def _traj_line(pose: np.ndarray) -> str:
    # repr is the shortest text that reads back to the same double.
    return " ".join(repr(float(v)) for v in np.asarray(pose, float).ravel()) + "\n"
