"""The sweep result store: one ``xarray.Dataset`` in Zarr, one point per chunk.

Created up front with every coordinate, unit and provenance attribute and with empty (NaN)
metric arrays; each finished point writes its own chunks, and ``done`` last, so a killed sweep
keeps every point it finished and a resumed one recomputes exactly the points whose ``done`` is
not set. Attributes hold no timestamps: a resumed store equals an uninterrupted one.
"""

from __future__ import annotations

import importlib.metadata
import json
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np

from vlcsim import __version__
from vlcsim.errors import ParameterError
from vlcsim.sweep.config import PARAMETERS, SweepConfig

FORMAT = "vlcsim-sweep"
FORMAT_VERSION = 1
DONE = "done"
SEED = "noise_seed"


def git_revision() -> str:
    """Commit of the vlcsim checkout (``+dirty`` if tracked files are modified), or
    ``"unknown"`` outside a git checkout."""
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if not rev:
        return "unknown"
    status = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, timeout=10).stdout
    return rev + ("+dirty" if status.strip() else "")


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def provenance(config: SweepConfig) -> dict:
    """Attributes describing how the store was made (JSON-ready, deterministic)."""
    from vlcsim.sweep.pipeline import sweep_camera
    from vlcsim.variant import choose_variant

    return {
        "format": FORMAT, "format_version": FORMAT_VERSION, "title": config.name,
        "vlcsim_version": __version__, "mitsuba_version": _version("mitsuba"),
        "drjit_version": _version("drjit"), "variant": choose_variant(),
        "git_revision": git_revision(), "seed": config.seed,
        "render_seed": config.fixed.get("render_seed", config.seed),
        "noise_seed_rule": "the 'seed' parameter if swept/fixed, else SeedSequence([seed, "
                           "crc32(point parameters)])",
        "scene": config.scene, "led": config.led, "camera": sweep_camera(config).to_dict(),
        "fixed": json.dumps(config.fixed), "detect": json.dumps(config.detect),
        "config": json.dumps(config.to_dict(), sort_keys=True),
        "metrics": list(config.metrics),
    }


def create_store(path, config: SweepConfig) -> None:
    """Write the empty store (coordinates, units, provenance; no metric chunks yet).

    The data variables are lazy (Dask) and not computed: only their metadata is written, and an
    unwritten chunk reads as the fill value (NaN for metrics, 0 for ``done`` and the seed), so
    creating a large store costs no per-chunk work.
    """
    import dask.array as da
    import xarray as xr

    from vlcsim.sweep.metrics import METRICS

    dims = tuple(config.axes)
    shape = config.shape
    coords = {}
    for name, values in config.axes.items():
        p = PARAMETERS[name]
        arr = np.array(values, dtype=object if p.kind == "str" else None)
        coords[name] = (name, arr, {"units": p.unit, "long_name": p.description,
                                    "level": p.level})
    data = {}
    for m in config.metrics:
        data[m] = (dims, da.full(shape, np.nan), {"units": METRICS[m].unit,
                                                   "long_name": METRICS[m].description})
    data[SEED] = (dims, da.zeros(shape, dtype=np.int64), {"units": "1",
                                                    "long_name": "sensor-noise seed of the point"})
    data[DONE] = (dims, da.zeros(shape, dtype=np.uint8), {"units": "1",
                                                    "long_name": "1 once the point is stored"})
    ds = xr.Dataset(data, coords=coords, attrs=provenance(config))
    chunks = (1,) * len(dims)
    # One value per chunk: compressing 8 bytes only costs time.
    encoding = {v: {"chunks": chunks, "compressors": None} for v in data}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zarr 3: string dtypes / consolidated metadata notes
        ds.to_zarr(str(path), mode="w", encoding=encoding, compute=False)


def open_store(path, config: SweepConfig, *, resume: bool, overwrite: bool):
    """Create the store (or reopen it with ``resume``); returns the zarr group."""
    import zarr

    path = Path(path)
    if path.exists():
        if resume:
            group = zarr.open_group(str(path), mode="r+")
            stored = group.attrs.get("config")
            if stored != json.dumps(config.to_dict(), sort_keys=True):
                raise ParameterError("out", str(path), "a store made by the same config to "
                                     "--resume (or --overwrite it)")
            return group
        if not overwrite:
            raise ParameterError("out", str(path), "a path that does not exist yet (or pass "
                                 "--resume / --overwrite)")
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    create_store(path, config)
    return zarr.open_group(str(path), mode="r+")


def done_mask(group, shape: tuple) -> np.ndarray:
    """Boolean array of the points already stored."""
    return np.asarray(group[DONE][...], dtype=bool).reshape(shape)


def write_points(group, results: list, metrics) -> None:
    """Write finished points ``[(index, {metric: value}, noise_seed), …]``: metrics, then done."""
    if not results:
        return
    index = tuple(np.array(axis) for axis in zip(*[r[0] for r in results], strict=True))
    scalar = len(results[0][0]) == 0
    for m in metrics:
        values = np.array([r[1][m] for r in results], dtype=np.float64)
        _set(group[m], index, values, scalar)
    _set(group[SEED], index, np.array([r[2] for r in results], dtype=np.int64), scalar)
    _set(group[DONE], index, np.ones(len(results), dtype=np.uint8), scalar)


def _set(array, index, values, scalar):
    if scalar:
        array[...] = values[0]
    else:
        array.vindex[index] = values
