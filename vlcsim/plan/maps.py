"""PNG maps of an evaluated layout, per camera: coverage at the target error, tags in view and
decodable, and the predicted position error, over the floor (the mean over each point's poses;
the error map shows each point's median, and black where most poses have no fix)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.io import atomic_path

MAPS = ("coverage", "tags", "error")


def _grid(points_m: np.ndarray, values: np.ndarray):
    xs, ys = np.unique(points_m[:, 0]), np.unique(points_m[:, 1])
    img = np.full((len(ys), len(xs)), np.nan)
    ix, iy = np.searchsorted(xs, points_m[:, 0]), np.searchsorted(ys, points_m[:, 1])
    img[iy, ix] = values
    return xs, ys, img


def write_maps(out_dir, room, poses, evaluation, positions_m, frequencies_hz) -> list[str]:
    """Write ``coverage.png``, ``tags.png`` and ``error.png`` (one panel per camera) into
    ``out_dir`` (atomically); returns their names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    pos = np.asarray(positions_m, float)
    freqs = np.asarray(frequencies_hz, float)
    names = list(evaluation.maps)
    written = []
    extent_of = None
    for kind in MAPS:
        fig, axes = plt.subplots(1, len(names) * (2 if kind == "tags" else 1),
                                 figsize=(4.6 * len(names) * (2 if kind == "tags" else 1), 4.2),
                                 squeeze=False)
        panels = []
        for name in names:
            m = evaluation.maps[name]
            if kind == "coverage":
                panels.append((name, f"coverage at {evaluation.target_error_m:.2f} m",
                               (m.error_m <= evaluation.target_error_m).mean(axis=1), (0, 1),
                               "viridis"))
            elif kind == "tags":
                top = max(1, int(m.in_view.max()))
                panels.append((name, "tags in view", m.in_view.mean(axis=1), (0, top), "magma"))
                panels.append((name, "decodable tags", m.decodable.mean(axis=1), (0, top),
                               "magma"))
            else:
                med = np.percentile(m.error_m, 50, axis=1, method="higher")
                panels.append((name, "predicted error (m, median)",
                               np.where(np.isfinite(med), med, np.nan), (0, max(
                                   2 * evaluation.target_error_m, 1e-3)), "plasma_r"))
        for ax, (name, what, values, (lo, hi), cmap) in zip(axes[0], panels, strict=True):
            xs, ys, img = _grid(poses.points_m, values)
            step = (xs[1] - xs[0]) if len(xs) > 1 else room.length_m
            extent_of = (xs[0] - step / 2, xs[-1] + step / 2, ys[0] - step / 2, ys[-1] + step / 2)
            ax.set_facecolor("black")
            im = ax.imshow(img, origin="lower", extent=extent_of, vmin=lo, vmax=hi, cmap=cmap,
                           interpolation="nearest")
            fig.colorbar(im, ax=ax, shrink=0.8)
            ax.scatter(pos[:, 0], pos[:, 1], c=freqs, cmap="tab10", marker="o", s=40,
                       edgecolors="white", linewidths=0.8)
            ax.set_xlim(0, room.length_m)
            ax.set_ylim(0, room.width_m)
            ax.set_aspect("equal")
            ax.set_title(f"{name}: {what}", fontsize=9)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
        fig.tight_layout()
        path = out_dir / f"{kind}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=90)
        plt.close(fig)
        written.append(path.name)
    return written
