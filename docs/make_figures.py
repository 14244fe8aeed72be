"""Draws docs/images/conventions.png: the axes, the cube-face layout and the dome-master orientation.

Run ``python docs/make_figures.py``; the figure follows docs/conventions.md.
"""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> None:
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))

    ax = axes[0]
    ax.set_title("World (seen from above): x east, y north, z up\nheading clockwise from +y")
    ax.annotate("", (1, 0), (0, 0), arrowprops=dict(arrowstyle="->", lw=2))
    ax.annotate("", (0, 1), (0, 0), arrowprops=dict(arrowstyle="->", lw=2))
    ax.text(1.05, -0.05, "+x (east, heading 90°)")
    ax.text(-0.1, 1.05, "+y (north, heading 0°)")
    h = np.radians(40)
    ax.annotate("", (0.8 * np.sin(h), 0.8 * np.cos(h)), (0, 0), arrowprops=dict(arrowstyle="->", color="tab:red", lw=2))
    arc = np.linspace(0, h, 30)
    ax.plot(0.35 * np.sin(arc), 0.35 * np.cos(arc), color="tab:red")
    ax.text(0.2, 0.45, "h", color="tab:red", fontsize=14)
    ax.text(0.55, 0.62, "forward", color="tab:red")
    ax.set_xlim(-0.4, 1.6), ax.set_ylim(-0.4, 1.3), ax.set_aspect("equal"), ax.axis("off")

    ax = axes[1]
    ax.set_title("Cube faces (l f r b t d), image up = local +y\nt: image top points back; d: image top points front")
    layout = {"t": (1, 2), "l": (0, 1), "f": (1, 1), "r": (2, 1), "b": (3, 1), "d": (1, 0)}
    for name, (cx, cy) in layout.items():
        ax.add_patch(plt.Rectangle((cx, cy), 1, 1, fill=False, lw=2))
        ax.text(cx + 0.5, cy + 0.5, name, ha="center", va="center", fontsize=20)
        ax.annotate("", (cx + 0.5, cy + 0.95), (cx + 0.5, cy + 0.7), arrowprops=dict(arrowstyle="->", color="gray"))
    ax.set_xlim(-0.2, 4.2), ax.set_ylim(-0.2, 3.2), ax.set_aspect("equal"), ax.axis("off")

    ax = axes[2]
    ax.set_title("Dome master (tilt 0): centre = zenith,\nbottom = front of the dome, right = local +x")
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(np.cos(t), np.sin(t), "k", lw=2)
    for theta in (30, 60):
        r = theta / 90
        ax.plot(r * np.cos(t), r * np.sin(t), color="gray", lw=0.8)
    ax.text(0, 0, "zenith", ha="center", va="center")
    ax.text(0, -1.12, "front (local +z)", ha="center")
    ax.text(0, 1.05, "back", ha="center")
    ax.text(1.05, 0, "right (+x)", va="center")
    ax.text(-1.05, 0, "left", va="center", ha="right")
    ax.text(0.55, 0.08, "θ = r·aperture/2", color="gray")
    ax.set_xlim(-1.5, 1.5), ax.set_ylim(-1.3, 1.3), ax.set_aspect("equal"), ax.axis("off")

    fig.tight_layout()
    out = os.path.join(HERE, "images", "conventions.png")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    fig.savefig(out, dpi=80)
    print(out)


if __name__ == "__main__":
    main()
