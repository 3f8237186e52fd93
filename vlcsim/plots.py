"""Plots of sweep results: heatmaps (with the 14 dB contour) and frequency-response lines.

``plot_result(ds)`` writes, for the first two numeric swept axes, one heatmap per metric (other
axes averaged: a mean of ``detected`` over a ``seed`` axis is the detection rate) with the
SNR = 14 dB contour drawn on every heatmap when ``snr_db`` was recorded, and — when
``frequency_hz`` and ``exposure_s`` are swept and a contrast metric was recorded — the frequency
response at each exposure against the closed form ``|sinc(f·τ_exp)|`` (thesis §3.2, Fig. 3.5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SNR_CONTOUR_DB = 14.0
CONTRASTS = ("contrast", "contrast_radiance")


def _numeric_axes(ds) -> list:
    return [d for d in ds.dims if np.issubdtype(ds[d].dtype, np.number) and ds.sizes[d] > 1]


def _reduce(da, keep):
    other = [d for d in da.dims if d not in keep]
    return da.mean(dim=other) if other else da


def _log_axis(values) -> bool:
    v = np.asarray(values, dtype=np.float64)
    return bool(np.all(v > 0) and v.max() / v.min() > 20)


def heatmaps(ds, out_dir, *, prefix: str) -> list[Path]:
    """One heatmap PNG per metric over the first two numeric axes; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vlcsim.io import atomic_path

    axes = _numeric_axes(ds)
    if len(axes) < 2:
        return []
    y, x = axes[0], axes[1]
    metrics = [m for m in ds.attrs.get("metrics", []) if m in ds]
    snr = _reduce(ds["snr_db"], (y, x)).transpose(y, x).values if "snr_db" in ds else None
    paths = []
    for m in metrics:
        da = _reduce(ds[m], (y, x)).transpose(y, x)
        fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=100)
        xv, yv = ds[x].values, ds[y].values
        mesh = ax.pcolormesh(xv, yv, da.values, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=f"{m} [{ds[m].attrs.get('units', '')}]")
        if snr is not None and np.nanmin(snr) < SNR_CONTOUR_DB < np.nanmax(snr):
            cs = ax.contour(xv, yv, snr, levels=[SNR_CONTOUR_DB], colors="white", linewidths=1.5)
            ax.clabel(cs, fmt=lambda v: f"{v:g} dB")
        if _log_axis(xv):
            ax.set_xscale("log")
        if _log_axis(yv):
            ax.set_yscale("log")
        ax.set_xlabel(f"{x} [{ds[x].attrs.get('units', '')}]")
        ax.set_ylabel(f"{y} [{ds[y].attrs.get('units', '')}]")
        ax.set_title(f"{ds.attrs.get('title', '')}: {m}")
        path = Path(out_dir) / f"{prefix}_{m}_heatmap.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
        plt.close(fig)
        paths.append(path)
    return paths


def frequency_response(ds, out_dir, *, prefix: str) -> list[Path]:
    """Tone depth vs frequency at each exposure, with the closed form ``K·|sinc(f·τ_exp)|``.

    ``K`` is the model's ``(2/π) sin(πD)·share`` (from ``contrast_model`` when recorded, else a
    least-squares fit of the measured curve), so the curves compare shape and level.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vlcsim.io import atomic_path

    measured = [m for m in CONTRASTS if m in ds]
    if "frequency_hz" not in ds.dims or not measured:
        return []
    keep = ("frequency_hz", "exposure_s") if "exposure_s" in ds.dims else ("frequency_hz",)
    f = ds["frequency_hz"].values
    fine = np.linspace(f.min(), f.max(), 400)
    exposures = ds["exposure_s"].values if "exposure_s" in ds.dims else [None]
    fig, ax = plt.subplots(figsize=(7.2, 4.8), dpi=100)
    colours = plt.cm.plasma(np.linspace(0, 0.85, len(exposures)))
    for n, (colour, t) in enumerate(zip(colours, exposures, strict=True)):
        sel = {} if t is None else {"exposure_s": t}
        tau = float(t) if t is not None else float(ds.attrs["camera"]["exposure_s"])
        sinc = np.abs(np.sinc(f * tau))
        if "contrast_model" in ds:
            model = _reduce(ds["contrast_model"], keep).sel(sel).values
            k = float(np.nanmedian(model[sinc > 0.05] / sinc[sinc > 0.05]))
        else:
            y = _reduce(ds[measured[0]], keep).sel(sel).values
            ok = np.isfinite(y)
            k = float(np.dot(y[ok], sinc[ok]) / max(np.dot(sinc[ok], sinc[ok]), 1e-300))
        ax.plot(fine, k * np.abs(np.sinc(fine * tau)), color=colour, lw=1,
                label=f"|sinc(f·{tau * 1e3:.3g} ms)| model")
        for m, marker in zip(measured, ("o", "x"), strict=False):
            ax.plot(f, _reduce(ds[m], keep).sel(sel).values, marker, color=colour, ms=4,
                    label=m if n == 0 else None)
    ax.set_xlabel("frequency_hz [Hz]")
    ax.set_ylabel("tone depth (relative amplitude of the fundamental)")
    ax.set_title(f"{ds.attrs.get('title', '')}: frequency response vs |sinc(f·τ_exp)|")
    ax.legend(fontsize=7, ncol=2)
    path = Path(out_dir) / f"{prefix}_frequency_response.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return [path]


def plot_result(ds, out_dir="renders", *, prefix: str | None = None) -> list[Path]:
    """Every plot for a sweep Dataset (or a path to its Zarr store); returns the PNG paths."""
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        path = Path(ds)
        if not path.exists():
            raise FileNotFoundError(f"no such sweep store: {path}")
        ds = xr.open_zarr(str(path), chunks=None)  # one chunk per point: skip Dask
    ds = ds.load()
    prefix = prefix or str(ds.attrs.get("title", "sweep"))
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return heatmaps(ds, out_dir, prefix=prefix) + frequency_response(ds, out_dir, prefix=prefix)
