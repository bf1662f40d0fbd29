"""A heap manifest for people: a text table, and a 1:1 top view to rebuild the heap on a real table.

The top view is drawn in world x (right) and y (up) around the table centre (0, 0). At scale 1:1
the PNG's DPI is set so that, printed at 100 %, 1 cm on paper is 1 cm on the table: the figure is
(extent in inches) x DPI pixels. Each object is its footprint (the convex hull of its mesh at its
pose projected on the table, recorded in the manifest), numbered as in the table, with its name;
a 5 cm grid with 1 cm ticks, a 10 cm scale bar, the camera's position (a cross, with the point on the
table it looks at; a camera farther than ``CAMERA_REACH_M`` beyond the heap, like GIGA's side view,
is an arrow on the sheet's edge pointing to it, with its coordinates, so the sheet stays the heap's
size) and the bin's walls, when the heap had a bin.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .manifest import HeapManifest

INCH_M = 0.0254
MARGIN_M = 0.03
GRID_M = 0.05
BAR_M = 0.10
CAMERA_REACH_M = 0.10  # a camera farther than this outside the heap's extent is drawn at the edge


def yaw_deg(T) -> tuple[float, str]:
    """Heading on the table (degrees from world x, (-180, 180]) of the body axis that lies flattest,
    and that axis's name: the x axis's heading means nothing when x stands upright."""
    R = np.asarray(T, dtype=float)[:3, :3]
    k = int(np.argmin(np.abs(R[2])))
    return float(math.degrees(math.atan2(R[1, k], R[0, k]))), "xyz"[k]


def heap_table(m: HeapManifest) -> str:
    """name, x, y, yaw and height (top above the table) of every object, in the manifest's order."""
    rows = [
        f"heap {m.condition}/{m.trial} of {m.protocol} (seed {m.heap_seed}, friction {m.friction:.3f}, "
        f"{m.backend.name} {m.backend.version}): {len(m.objects)} objects",
        f"{'#':>3}  {'name':40s} {'x (m)':>8} {'y (m)':>8} {'yaw (deg)':>11} {'height (m)':>10}",
    ]
    for o in m.objects:
        T = np.asarray(o.world_T_body)
        yaw, axis = yaw_deg(T)
        rows.append(
            f"{o.index + 1:>3}  {o.name:40s} {T[0, 3]:8.4f} {T[1, 3]:8.4f} {yaw:7.1f} ({axis}) {o.top_z_m:10.4f}"
        )
    rows.append(
        "x, y: the object's mesh frame origin on the table; yaw: heading of its flattest body axis from "
        "world x; height: its top above the table"
    )
    cam = np.asarray(m.camera.world_T_camera)
    rows.append(f"camera at x {cam[0, 3]:.4f}, y {cam[1, 3]:.4f}, z {cam[2, 3]:.4f} m")
    return "\n".join(rows)


def bin_walls(sim: dict) -> list[np.ndarray]:
    """The bin's outer and inner rectangles (4x2 corner arrays, world xy), none without a bin."""
    b = sim.get("bin")
    if not b:
        return []
    pose = b.get("pose") or {}
    cx, cy = pose.get("xy_m", [0.0, 0.0])
    yaw = math.radians(pose.get("yaw_deg", 0.0))
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    sx, sy = b["inner_size_m"]
    t = b.get("wall_thickness_m", 0.01)
    out = []
    for hx, hy in ((sx / 2 + t, sy / 2 + t), (sx / 2, sy / 2)):
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        out.append(corners @ R.T + [cx, cy])
    return out


def _camera_target(T: np.ndarray) -> np.ndarray | None:
    """Where the optical axis meets the table (z = 0), if it does."""
    z_axis, origin = T[:3, 2], T[:3, 3]
    if z_axis[2] >= -1e-9:
        return None
    s = -origin[2] / z_axis[2]
    return (origin + s * z_axis)[:2]


def _heap_box(m: HeapManifest) -> tuple[np.ndarray, np.ndarray]:
    pts = [np.asarray(o.footprint_xy_m) for o in m.objects]
    pts += bin_walls(m.sim)
    pts.append(np.zeros((1, 2)))  # the table centre
    xy = np.vstack(pts)
    return xy.min(axis=0), xy.max(axis=0)


def camera_on_sheet(m: HeapManifest) -> bool:
    """Whether the camera's xy is drawn where it is (near the heap) or as an arrow at the edge."""
    lo, hi = _heap_box(m)
    c = np.asarray(m.camera.world_T_camera)[:2, 3]
    return bool(np.all(c >= lo - CAMERA_REACH_M) and np.all(c <= hi + CAMERA_REACH_M))


def layout_extent(m: HeapManifest) -> tuple[float, float, float, float]:
    lo, hi = _heap_box(m)
    if camera_on_sheet(m):
        c = np.asarray(m.camera.world_T_camera)[:2, 3]
        lo, hi = np.minimum(lo, c), np.maximum(hi, c)
    lo, hi = lo - MARGIN_M, hi + MARGIN_M
    lo[1] -= 0.02  # room for the scale bar
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _edge_point(x0, x1, y0, y1, towards: np.ndarray, inset: float = 0.012) -> np.ndarray:
    """Where the ray from the sheet's centre toward ``towards`` leaves the sheet, ``inset`` inside."""
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    d = towards - c
    half = np.array([(x1 - x0) / 2 - inset, (y1 - y0) / 2 - inset])
    s = np.min(np.where(np.abs(d) > 1e-12, half / np.maximum(np.abs(d), 1e-12), np.inf))
    return c + d * s


def write_layout(m: HeapManifest, out: Path, scale: float = 1.0, dpi: float = 100.0) -> dict:
    """Draw the top view to ``out`` (PNG). ``scale`` is paper/table (1.0 = 1:1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    x0, x1, y0, y1 = layout_extent(m)
    w_in, h_in = (x1 - x0) * scale / INCH_M, (y1 - y0) * scale / INCH_M
    fig = plt.figure(figsize=(w_in, h_in), dpi=dpi)
    ax = fig.add_axes((0, 0, 1, 1))  # the whole figure is the table: no margins that would break the scale
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_axis_off()
    for g in np.arange(math.floor(x0 / 0.01) * 0.01, x1, 0.01):
        major = abs(g / GRID_M - round(g / GRID_M)) < 1e-6
        ax.axvline(g, color="0.75" if major else "0.92", lw=0.6 if major else 0.3, zorder=0)
    for g in np.arange(math.floor(y0 / 0.01) * 0.01, y1, 0.01):
        major = abs(g / GRID_M - round(g / GRID_M)) < 1e-6
        ax.axhline(g, color="0.75" if major else "0.92", lw=0.6 if major else 0.3, zorder=0)
    ax.plot([0], [0], marker="+", color="0.3", ms=10, zorder=1)
    ax.annotate("table centre (0, 0)", (0, 0), xytext=(4, -10), textcoords="offset points", fontsize=6, color="0.3")
    for poly in bin_walls(m.sim):
        ax.add_patch(Polygon(poly, closed=True, fill=False, ec="saddlebrown", lw=1.5, zorder=2))
    colors = plt.get_cmap("tab10")
    for o in m.objects:
        fp = np.asarray(o.footprint_xy_m)
        c = colors(o.index % 10)
        ax.add_patch(Polygon(fp, closed=True, fc=(*c[:3], 0.25), ec=c, lw=1.2, zorder=3))
        T = np.asarray(o.world_T_body)
        ax.plot([T[0, 3]], [T[1, 3]], marker=".", color=c, zorder=4)
        cx, cy = fp.mean(axis=0)
        ax.text(cx, cy, f"{o.index + 1}", ha="center", va="center", fontsize=9, weight="bold", zorder=5)
        ax.text(
            cx,
            fp[:, 1].min() - 0.003,
            f"{o.index + 1}: {o.name} (top {o.top_z_m * 100:.1f} cm)",
            ha="center",
            va="top",
            fontsize=5,
            zorder=5,
        )
    cam = np.asarray(m.camera.world_T_camera)
    target = _camera_target(cam)
    if camera_on_sheet(m):
        ax.plot([cam[0, 3]], [cam[1, 3]], marker="x", color="crimson", ms=8, mew=2, zorder=6)
        ax.annotate(
            f"camera, {cam[2, 3] * 100:.1f} cm up",
            (cam[0, 3], cam[1, 3]),
            xytext=(6, 4),
            textcoords="offset points",
            fontsize=6,
            color="crimson",
        )
        if target is not None:
            ax.annotate(
                "", target, (cam[0, 3], cam[1, 3]), arrowprops={"arrowstyle": "->", "color": "crimson", "lw": 0.8}
            )
    else:  # off the sheet: an arrow at the edge pointing to it
        edge = _edge_point(x0, x1, y0, y1, cam[:2, 3])
        back = edge + (np.array([(x0 + x1) / 2, (y0 + y1) / 2]) - edge) * 0.12
        ax.annotate("", edge, back, arrowprops={"arrowstyle": "->", "color": "crimson", "lw": 1.2}, zorder=6)
        ax.annotate(
            f"camera at x {cam[0, 3] * 100:.1f}, y {cam[1, 3] * 100:.1f}, {cam[2, 3] * 100:.1f} cm up",
            back,
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=6,
            color="crimson",
        )
        if target is not None:
            ax.plot([target[0]], [target[1]], marker="o", mfc="none", color="crimson", ms=6, zorder=6)
    bx, by = x0 + 0.01, y0 + 0.012
    ax.plot([bx, bx + BAR_M], [by, by], color="black", lw=3, solid_capstyle="butt", zorder=6)
    ax.text(
        bx + BAR_M / 2,
        by + 0.003,
        "10 cm" + ("" if scale == 1.0 else f" (scale {scale:g})"),
        ha="center",
        va="bottom",
        fontsize=7,
    )
    ax.text(
        x1 - 0.005,
        y0 + 0.005,
        f"{m.protocol} {m.condition}/{m.trial}, seed {m.heap_seed}; grid 5 cm / 1 cm; x right, y up",
        ha="right",
        va="bottom",
        fontsize=5,
        color="0.3",
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    from PIL import Image

    with Image.open(out) as im:
        w_px, h_px = im.size
    return {
        "width_px": w_px,
        "height_px": h_px,
        "width_cm": (x1 - x0) * scale * 100,
        "height_cm": (y1 - y0) * scale * 100,
    }
