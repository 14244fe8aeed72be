"""A picture of a milling job: plan view of the passes over the model, and a section."""
from __future__ import annotations

import os
import typing

import numpy as np

if typing.TYPE_CHECKING:
    from .plan import MillJob

__all__ = ["render_toolpath"]


def render_toolpath(job: MillJob, path: str | os.PathLike, *, dpi: int = 110) -> None:
    """A PNG of the job: plan view of the passes over the surface (engraved lines too), and a section through
    the middle of the raster passes."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from projections.imageio import write_image

    from matplotlib.patches import Rectangle

    s = job.settings
    rx, ry = job.steps
    ox, oy = job.offset
    ny, nx = job.surface.shape
    mx, my = job.size[0], job.size[1]
    sx, sy = s.stock[0], s.stock[1]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1, 1.2]})
    ax.imshow(job.surface, origin="lower", extent=(ox, ox + mx, oy, oy + my), cmap="terrain")
    ax.add_patch(Rectangle((0, 0), sx, sy, fill=False, color="tab:brown", lw=0.8, label="stock"))
    colours = {"roughing": "tab:orange", "finishing": "black", "engraving": "tab:blue"}
    for p in job.passes:
        for k, cut in enumerate(p.cuts):
            ax.plot(cut[:, 0], cut[:, 1], lw={"finishing": 0.25, "engraving": 1.0}.get(p.name, 0.6),
                    color=colours.get(p.name, "blue"), label=f"{p.name} (r {p.tool_radius:g} mm)" if k == 0 else None)
    ax.set(title="toolpath, plan view (mm)", xlabel="X", ylabel="Y", xlim=(-2, sx + 2), ylim=(-2, sy + 2))
    rapids = []
    for p in job.passes:
        for cut in p.cuts:
            rapids.append(cut[0, :2])
            rapids.append(cut[-1, :2])
    if len(rapids) > 2:
        r = np.array(rapids[1:-1]).reshape(-1, 2, 2)
        for seg in r:
            ax.plot(seg[:, 0], seg[:, 1], color="tab:red", lw=0.8, ls="--")
        ax.plot([], [], color="tab:red", lw=0.8, ls="--", label=f"rapids at Z {s.safe_height:g}")
    ax.legend(loc="upper right", fontsize=8)
    rasters = [p for p in job.passes if p.name in ("roughing", "finishing")]  # engraving follows lines, not rows
    fin = rasters[-1]
    lines_y = np.unique(np.concatenate([c[:, 1] for c in fin.cuts]))
    y_mid = float(lines_y[np.argmin(np.abs(lines_y - (oy + my / 2)))])
    row = min(max(int(round((y_mid - oy) / ry)), 0), ny - 1)
    xs = ox + np.arange(nx) * rx
    bx.fill_between(xs, -s.stock[2], job.surface[row], color="0.85", label="terrain (model)")
    bx.plot(xs, job.surface[row], color="0.45", lw=0.8)
    for p in rasters:
        ys = np.unique(np.concatenate([c[1:, 1][(np.diff(c[:, 1]) == 0) & (np.diff(c[:, 0]) != 0)] for c in p.cuts]))
        y_line = ys[np.argmin(np.abs(ys - y_mid))]  # the raster line (not a link along the edge) nearest the middle
        deepest = _lowest_along(p.cuts, y_line, xs)  # the lowest the tool got at each X over all layers
        bx.plot(xs, deepest, lw=0.7, color=colours.get(p.name, "blue"), label=f"{p.name} tool tip (Y {y_line:.1f})")
    bx.axhline(0, color="tab:brown", lw=0.8, label="stock top")
    bx.axhline(s.safe_height, color="tab:red", lw=0.8, ls="--", label="safe height (rapids)")
    bx.set(title=f"section at Y = {y_mid:.1f} mm", xlabel="X (mm)", ylabel="Z (mm)")
    bx.legend(loc="lower right", fontsize=8)
    st = job.stats()
    fig.suptitle(f"model {st['model_mm'][0]:.0f}×{st['model_mm'][1]:.0f} mm, relief {st['model_mm'][2]:.1f} mm, "
                 f"{st['cuts']} cuts, {st['feed_length_mm'] / 1000:.1f} m of feed, ≈{st['estimated_minutes']:.0f} min")
    fig.tight_layout()
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    write_image(os.fspath(path), rgba.astype(np.uint8), channels=("R", "G", "B"), bits=8)


def _lowest_along(cuts, y_line: float, xs: np.ndarray) -> np.ndarray:
    """The lowest tool tip over ``xs`` of every move along the line Y = ``y_line`` (inf where none passes).

    Straight stretches keep only their end points (the G-code's moves), so each run of points on the line is
    interpolated between them rather than read point by point.
    """
    out = np.full(xs.size, np.inf)
    for cut in cuts:
        on = np.abs(cut[:, 1] - y_line) < 1e-9
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
        for start, stop in zip(edges[::2], edges[1::2]):
            run = cut[start:stop]
            if len(run) < 2:
                continue
            run = run[np.argsort(run[:, 0], kind="stable")]
            inside = (xs >= run[0, 0] - 1e-9) & (xs <= run[-1, 0] + 1e-9)
            out[inside] = np.minimum(out[inside], np.interp(xs[inside], run[:, 0], run[:, 2]))
    return out
