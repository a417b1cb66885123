"""A top-down plan of a composed home as a PNG: rooms, furniture, people, gaze, relations."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from s3dsg.io import atomic_write_bytes
from s3dsg.relations import SUPPORT_FRAMES
from s3dsg.scene import SceneRecord

FRAME_COLOURS = {
    "SPEAK": "#ff5f1f",
    "LISTEN": "#39ff14",
    "SEE": "#1f77b4",
    "SIT": "#8c564b",
    "STAND": "#7f7f7f",
    "LIE": "#9467bd",
    "COOK": "#d62728",
    "READ": "#bcbd22",
    "USE": "#17becf",
    "REST": "#e377c2",
    "INTERACT": "#ff9896",
}
SKIP_LABELS = {"floor", "ceiling", "wall", "rug"}


def plan_png(record: SceneRecord, dpi: int = 110) -> bytes:
    """Render the plan; deterministic bytes for the same record."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

    lo = np.array([min(r.lower[0] for r in record.rooms), min(r.lower[1] for r in record.rooms)])
    hi = np.array([max(r.upper[0] for r in record.rooms), max(r.upper[1] for r in record.rooms)])
    width = hi[0] - lo[0]
    fig, ax = plt.subplots(figsize=(2.0 + width * 1.1, 1.2 + (hi[1] - lo[1]) * 1.1))
    for r in record.rooms:
        ax.add_patch(
            Rectangle(
                r.lower,
                r.upper[0] - r.lower[0],
                r.upper[1] - r.lower[1],
                fill=True,
                facecolor="#f4f1ea",
                edgecolor="black",
                linewidth=2.5,
            )
        )
        ax.text(
            r.lower[0] + 0.12,
            r.upper[1] - 0.15,
            r.type.replace("_", " "),
            fontsize=9,
            va="top",
            style="italic",
            color="#555555",
        )
    for o in record.openings:
        colour = "#c8a165" if o.kind == "door" else "#6fa8dc"
        horizontal = abs(o.normal[1]) > 0.5
        x, y = o.center[0], o.center[1]
        dx, dy = (o.width / 2, 0) if horizontal else (0, o.width / 2)
        ax.plot([x - dx, x + dx], [y - dy, y + dy], color=colour, linewidth=5, solid_capstyle="butt")
    for obj in record.objects:
        if obj.category == "structure" or obj.semantic_class in ("door", "window"):
            continue
        corners = obj.box.corners()
        bottom = corners[corners[:, 2] <= corners[:, 2].min() + 1e-6][:, :2]
        hull = bottom[[0, 1, 3, 2]] if len(bottom) == 4 else bottom
        small = obj.category == "small_object"
        ax.add_patch(
            Polygon(
                hull,
                closed=True,
                facecolor="#d9d2c5" if not small else "#b0a999",
                edgecolor="#6b6257",
                linewidth=0.8,
                alpha=0.9,
            )
        )
        if obj.semantic_class not in SKIP_LABELS and not small:
            ax.text(
                obj.center[0],
                obj.center[1],
                obj.class_name.replace("_", " "),
                fontsize=6,
                ha="center",
                va="center",
                color="#333333",
            )
    heads = {h.id: np.asarray(h.state.head_position) for h in record.humans}
    centres = {o.id: np.asarray(o.center) for o in record.objects} | heads
    for rel in record.relationships:
        if rel.frame in SUPPORT_FRAMES or rel.object not in centres:
            continue
        a, b = heads[rel.subject], centres[rel.object]
        ax.annotate(
            "",
            xy=b[:2],
            xytext=a[:2],
            arrowprops={
                "arrowstyle": "->",
                "color": FRAME_COLOURS.get(rel.frame, "black"),
                "linewidth": 1.4,
                "linestyle": "--" if rel.kind == "remote" else "-",
                "shrinkA": 6,
                "shrinkB": 4,
            },
        )
    for h in record.humans:
        p = heads[h.id]
        g = np.asarray(h.state.gaze_direction)
        ax.add_patch(plt.Circle(p[:2], 0.2, color="#2b2b2b", zorder=5))
        ax.arrow(p[0], p[1], g[0] * 0.45, g[1] * 0.45, width=0.025, color="#ffbf00", zorder=6)
        ax.text(p[0], p[1] - 0.32, f"{h.id}\n{h.state.posture}", fontsize=6, ha="center", va="top", zorder=7)
    used = sorted({r.frame for r in record.relationships if r.frame in FRAME_COLOURS})
    handles = [plt.Line2D([], [], color=FRAME_COLOURS[f], label=f) for f in used]
    handles.append(plt.Line2D([], [], color="black", linestyle="--", label="remote"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ax.set_xlim(lo[0] - 0.3, hi[0] + 0.3)
    ax.set_ylim(lo[1] - 0.3, hi[1] + 0.3)
    ax.set_aspect("equal")
    ax.set_title(
        f"{record.scene_id}: {len(record.humans)} people, {len(record.relationships)} relations", fontsize=9
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    buffer = io.BytesIO()
    # No metadata: the same record must give the same bytes.
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def write_plan(path: str | Path, record: SceneRecord) -> Path:
    return atomic_write_bytes(path, plan_png(record))
