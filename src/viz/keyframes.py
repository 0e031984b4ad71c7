"""Keyframe figures drawn with matplotlib, no Vulkan: a few frames of a motion side by side.

Hand links are drawn as their collision capsules and boxes, object parts as their convex hulls
(``src.viz.geometry``), shaded by a fixed light; the table top is a square at its height. The
view matches the env's render camera (``src.envs.cameras``: in front of the table, toward the
right hand, above).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from src.envs.cameras import RENDER_EYE_W, TARGET_W
from src.viz.geometry import Mesh

COLOURS = {
    "hand": (0.93, 0.72, 0.58),
    "top": (0.30, 0.55, 0.85),
    "bottom": (0.55, 0.62, 0.70),
    "table": (0.85, 0.85, 0.82),
}
LIGHT_W = np.array([0.4, -0.3, 0.85]) / np.linalg.norm([0.4, -0.3, 0.85])
#: half width (m) of the cube around TARGET_W that a panel shows
VIEW_HALF = 0.24


def view_angles(eye=RENDER_EYE_W, target=TARGET_W) -> tuple[float, float]:
    """matplotlib (elevation, azimuth) in degrees of a camera at ``eye`` looking at ``target``."""
    d = np.asarray(eye, dtype=float) - np.asarray(target, dtype=float)
    return float(np.degrees(np.arctan2(d[2], np.hypot(d[0], d[1])))), float(np.degrees(np.arctan2(d[1], d[0])))


def shaded_colours(triangles: np.ndarray, colour) -> np.ndarray:
    """Per-face RGB (F, 3): the base colour dimmed by the angle between the face and the light."""
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12
    lit = 0.45 + 0.55 * np.abs(normals @ LIGHT_W)  # two-sided: hull winding is not always outward
    return np.clip(np.asarray(colour)[None] * lit[:, None], 0, 1)


def draw_meshes(ax, meshes: Sequence[Mesh], centre=TARGET_W, half: float = VIEW_HALF) -> None:
    """One 3-D panel: the meshes (the table as a square at its top height) around ``centre``."""
    cx, cy, cz = centre
    for mesh in meshes:
        if mesh.kind == "table":
            top = float(mesh.triangles[..., 2].max())
            tx, ty = TARGET_W[0], TARGET_W[1]  # the table stays put when the view follows the object
            x0, x1, y0, y1 = tx - 1.4 * half, tx + 1.4 * half, ty - 1.4 * half, ty + 1.4 * half
            square = np.array([[[x0, y0, top], [x1, y0, top], [x1, y1, top], [x0, y1, top]]])
            ax.add_collection3d(Poly3DCollection(square, facecolors=[COLOURS["table"]], edgecolors="none", alpha=0.6))
    solid = [m for m in meshes if m.kind != "table"]
    if solid:
        # One collection: matplotlib orders faces by depth within a collection, not across them.
        triangles = np.concatenate([m.triangles for m in solid])
        colours = np.concatenate([shaded_colours(m.triangles, COLOURS[m.kind]) for m in solid])
        ax.add_collection3d(Poly3DCollection(triangles, facecolors=colours, edgecolors="none", linewidths=0))
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy - half, cy + half)
    ax.set_zlim(cz - half * 0.6, cz + half * 1.4)
    ax.set_box_aspect((1, 1, 1))
    elev, azim = view_angles()
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()


def keyframe_figure(
    frames: Sequence[Sequence[Mesh]],
    titles: Sequence[str],
    path: str | Path,
    title: str = "",
    panel_inches: float = 2.6,
    dpi: int = 90,
    centres: Sequence | None = None,
) -> Path:
    """Save the panels side by side as one PNG (frames: per panel the meshes of one state;
    ``centres``: per panel the point the view is centred on, default the table's middle)."""
    fig = plt.figure(figsize=(panel_inches * len(frames), panel_inches + (0.35 if title else 0.1)), dpi=dpi)
    for i, (meshes, label) in enumerate(zip(frames, titles)):
        ax = fig.add_subplot(1, len(frames), i + 1, projection="3d")
        draw_meshes(ax, meshes, centre=TARGET_W if centres is None else centres[i])
        ax.set_title(label, fontsize=9, pad=0)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.88 if title else 0.95, wspace=0)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    tmp.replace(path)  # readers never see half a file
    return path
