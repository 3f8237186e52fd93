"""Plots of sweep results: heatmaps (with the detection-threshold contour) and frequency responses.

``plot_result(ds)`` writes, for the first two numeric swept axes, one heatmap per metric (other
axes averaged: a mean of ``detected`` over a ``seed`` axis is the detection rate) with the
SNR = :data:`SNR_CONTOUR_DB` contour drawn on every heatmap when ``snr_db`` was recorded, and —
when ``frequency_hz`` is swept and a contrast metric was recorded — the frequency response at
each exposure: the measured tone depths, the sampled model ``contrast_model`` (aliased harmonics,
:mod:`vlcsim.sweep.tone_model`) when recorded, and the continuous-time fundamental
``K·|sinc(f·τ_exp)|`` (thesis §3.2, Fig. 3.5) for reference.

Only stores written by ``vlcsim sweep`` are plotted, and a variable whose metadata is broken
(listed but missing, not over the swept axes, not numeric, no ``units``) is an error, never
skipped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.detect.spectrum import SNR_THRESHOLD_DB
from vlcsim.errors import ParameterError
from vlcsim.io import check_writable_folder
from vlcsim.sweep.store import FORMAT, store_format

#: Level of the contour drawn on the heatmaps: the detector's decision threshold (dB).
SNR_CONTOUR_DB = SNR_THRESHOLD_DB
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
    metrics = checked_metrics(ds)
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
    """Tone depth vs frequency at each exposure: measured, the sampled model (when recorded) and
    the continuous-time fundamental ``K·|sinc(f·τ_exp)|``.

    ``K`` is a least-squares fit of ``|sinc|`` to the sampled model when recorded (else to the
    measured curve), so the dotted curve shows what the continuous-time fundamental alone
    predicts, and the gap to the sampled model what the aliased harmonics add.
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
        ref = "contrast_model" if "contrast_model" in ds else measured[0]
        y = _reduce(ds[ref], keep).sel(sel).values
        ok = np.isfinite(y)
        k = float(np.dot(y[ok], sinc[ok]) / max(np.dot(sinc[ok], sinc[ok]), 1e-300))
        ax.plot(fine, k * np.abs(np.sinc(fine * tau)), color=colour, lw=1, ls=":",
                label=f"continuous fundamental |sinc(f·{tau * 1e3:.3g} ms)|")
        if "contrast_model" in ds:
            ax.plot(f, _reduce(ds["contrast_model"], keep).sel(sel).values, "-", color=colour,
                    lw=1.5, label="sampled model (aliased harmonics)" if n == 0 else None)
        for m, marker in zip(measured, ("o", "x"), strict=False):
            ax.plot(f, _reduce(ds[m], keep).sel(sel).values, marker, color=colour, ms=4,
                    label=m if n == 0 else None)
    ax.set_xlabel("frequency_hz [Hz]")
    ax.set_ylabel("tone depth (relative amplitude of the fundamental)")
    ax.set_title(f"{ds.attrs.get('title', '')}: frequency response (row-sampled model)")
    ax.legend(fontsize=7, ncol=2)
    path = Path(out_dir) / f"{prefix}_frequency_response.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return [path]


def checked_metrics(ds) -> list[str]:
    """The store's metrics, each checked: listed in ``attrs['metrics']``, present, numeric, over
    the swept axes and with a ``units`` attribute (a one-line ParameterError otherwise)."""
    listed = ds.attrs.get("metrics")
    if not isinstance(listed, list) or not all(isinstance(m, str) for m in listed):
        raise ParameterError("result.attrs.metrics", listed, "a list of metric names")
    axes = {d for d in ds.dims}
    for m in listed:
        if m not in ds.data_vars:
            raise ParameterError(f"result.{m}", "missing", "every listed metric in the store")
        da = ds[m]
        if set(da.dims) != axes or not np.issubdtype(da.dtype, np.number):
            raise ParameterError(f"result.{m}", f"dims {da.dims}, dtype {da.dtype}",
                                 "a numeric variable over the swept axes " + str(tuple(ds.dims)))
        if not isinstance(da.attrs.get("units"), str):
            raise ParameterError(f"result.{m}.units", da.attrs.get("units"), "a units string")
    return listed


def open_result(path):
    """The Dataset of a store written by ``vlcsim sweep`` (one-line errors for anything else)."""
    import xarray as xr

    path = Path(path)
    if not path.exists():
        raise ParameterError("result", str(path), "an existing sweep store (Zarr folder)")
    if store_format(path) != FORMAT:
        raise ParameterError("result", str(path), "a Zarr store written by 'vlcsim sweep' "
                             f"(no zarr.json with format='{FORMAT}')")
    try:
        return xr.open_zarr(str(path), chunks=None).load()  # one chunk per point: skip Dask
    except Exception as err:  # noqa: BLE001 - any decoding failure of a damaged store
        raise ParameterError("result", str(path), f"an intact sweep store ({type(err).__name__}: "
                             f"{str(err).splitlines()[0] if str(err) else ''})") from None


def plot_result(ds, out_dir="renders", *, prefix: str | None = None) -> list[Path]:
    """Every plot for a sweep Dataset (or a path to its Zarr store); returns the PNG paths."""
    import xarray as xr

    out_dir = Path(out_dir)
    check_writable_folder(out_dir, name="out_dir")
    ds = open_result(ds) if not isinstance(ds, xr.Dataset) else ds.load()
    checked_metrics(ds)
    prefix = prefix or str(ds.attrs.get("title", "sweep"))
    out_dir.mkdir(parents=True, exist_ok=True)
    return heatmaps(ds, out_dir, prefix=prefix) + frequency_response(ds, out_dir, prefix=prefix)
