"""The sweep result store: one ``xarray.Dataset`` in Zarr, one point per chunk.

Created up front with every coordinate, unit and provenance attribute and with empty (NaN)
metric arrays, under a temporary name renamed into place once complete (a kill during creation
leaves no half-made store); each finished point writes its own chunks, and ``done`` last, so a
killed sweep keeps every point it finished. A resumed one recomputes every point whose ``done``
is not set *or* whose data chunks are missing or unreadable. Attributes hold no timestamps: a
resumed store equals an uninterrupted one.

One writer at a time: the writer holds an exclusive ``flock`` on ``.vlcsim.lock`` inside the
store (taken before the store appears under its name), so a second sweep into the same store —
new, resumed or overwritten — is refused instead of interleaving its points. Only a store whose
root attributes say ``format = "vlcsim-sweep"`` is ever resumed or overwritten.
"""

from __future__ import annotations

import fcntl
import importlib.metadata
import json
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np

from vlcsim import __version__
from vlcsim.errors import ParameterError
from vlcsim.sweep.config import SweepConfig, sweep_camera
from vlcsim.sweep.metrics import METRICS
from vlcsim.sweep.parameters import PARAMETERS

FORMAT = "vlcsim-sweep"
FORMAT_VERSION = 1
DONE = "done"
SEED = "noise_seed"
LOCK = ".vlcsim.lock"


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
    """Write the empty store (coordinates, units, provenance; no metric chunks yet) at ``path``.

    The data variables are lazy (Dask) and not computed: only their metadata is written, and an
    unwritten chunk reads as the fill value (NaN for metrics, 0 for ``done`` and the seed), so
    creating a large store costs no per-chunk work.
    """
    import dask.array as da
    import xarray as xr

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


def store_format(path) -> str | None:
    """The ``format`` attribute of the Zarr group at ``path`` (None if it is not a readable
    Zarr v3 group: no folder, no or garbage ``zarr.json``)."""
    try:
        meta = json.loads((Path(path) / "zarr.json").read_text())
    except (OSError, ValueError):  # missing, unreadable, not UTF-8, not JSON
        return None
    attrs = meta.get("attributes") if isinstance(meta, dict) else None
    value = attrs.get("format") if isinstance(attrs, dict) else None
    return value if isinstance(value, str) else None


def is_sweep_store(path) -> bool:
    """Whether ``path`` is a store written by :func:`create_store` (its marker attribute)."""
    return Path(path).is_dir() and store_format(path) == FORMAT


class StoreLock:
    """An exclusive, non-blocking ``flock`` on ``<store>/.vlcsim.lock`` (holds the writer's pid).

    The kernel drops the lock when the process dies, so a killed sweep never blocks the next.
    """

    def __init__(self, store, out):
        self.out = str(out)
        self._fd = os.open(Path(store) / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            raise ParameterError("out", self.out, f"a store no other sweep is writing (pid "
                                 f"{holder} holds it)") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, str(os.getpid()).encode(), 0)

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _new_store(path: Path, config: SweepConfig) -> tuple:
    """Create the store under a temporary name beside ``path``, lock it, rename it into place.

    Refused (one-line error) if ``path`` appeared meanwhile: the rename never replaces a folder
    that is not empty. Returns ``(group, lock)``.
    """
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.creating-{os.getpid()}-"))
    try:
        create_store(tmp, config)  # (mode "w" empties the folder: the lock comes after)
        lock = StoreLock(tmp, path)
        try:
            os.rename(tmp, path)
        except OSError:
            lock.release()
            raise ParameterError("out", str(path), "a path that does not exist yet (another "
                                 "sweep created it meanwhile)") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _open(path), lock


def _open(path: Path):
    import zarr

    with zarr.config.set({"array.write_empty_chunks": True}):
        return zarr.open_group(str(path), mode="r+")


def clean_stale(parent: Path) -> None:
    """Remove stores left half-created (``.NAME.creating-PID-*``) by processes no longer alive."""
    for tmp in parent.glob(".*.creating-*-*"):
        pid = tmp.name.rsplit(".creating-", 1)[1].split("-", 1)[0]
        if pid.isdigit() and not pid_alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True)


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def open_store(path, config: SweepConfig, *, resume: bool, overwrite: bool) -> tuple:
    """Create the store (or reopen it with ``resume``, replace it with ``overwrite``).

    Returns ``(group, lock)``: the zarr group and the writer's :class:`StoreLock` (release it
    when done). Every refusal is a one-line :class:`ParameterError` naming ``out``.
    """
    path = Path(path)
    parent = path.parent
    if parent.exists() and not parent.is_dir():
        raise ParameterError("out", str(path), "a path whose parent is a folder "
                             f"({parent} is a file)")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        clean_stale(parent)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise PermissionError(f"cannot write in {parent}")
        if not (path.exists() or path.is_symlink()):
            return _new_store(path, config)
        if not is_sweep_store(path):
            what = "a vlcsim sweep store" if path.is_dir() else "a folder"
            action = "--resume" if resume else "--overwrite" if overwrite else "write"
            raise ParameterError("out", str(path), f"{what} to {action} (it exists and is not "
                                 "one: no zarr.json with format='vlcsim-sweep')"
                                 if resume or overwrite else "a path that does not exist yet "
                                 "(or pass --resume / --overwrite for a vlcsim sweep store)")
        if resume:
            lock = StoreLock(path, path)
            try:
                group = _open(path)
                stored = group.attrs.get("config")
            except Exception as err:  # noqa: BLE001 - any decoding failure of a damaged store
                lock.release()
                raise ParameterError("out", str(path), f"an intact vlcsim sweep store "
                                     f"({type(err).__name__})") from None
            if stored != json.dumps(config.to_dict(), sort_keys=True):
                lock.release()
                raise ParameterError("out", str(path), "a store made by the same config to "
                                     "--resume (or --overwrite it)")
            return group, lock
        if not overwrite:
            raise ParameterError("out", str(path), "a path that does not exist yet (or pass "
                                 "--resume / --overwrite)")
        old = StoreLock(path, path)  # refuse to replace a store another sweep is writing
        try:
            trash = Path(tempfile.mkdtemp(dir=parent, prefix=f".{path.name}.old-"))
            os.rename(path, trash / "store")
        finally:
            old.release()
        shutil.rmtree(trash, ignore_errors=True)
        return _new_store(path, config)
    except PermissionError as err:
        raise ParameterError("out", str(path), f"a writable location ({err.strerror or err})") \
            from None
    except OSError as err:
        raise ParameterError("out", str(path), f"a writable store path "
                             f"({err.strerror or type(err).__name__})") from None


def _chunk_indices(path: Path, name: str, ndim: int) -> set:
    """Indices of the chunks of variable ``name`` present on disk (one point per chunk)."""
    root = path / name / "c"
    if ndim == 0:
        return {()} if root.is_file() else set()
    found = set()
    for folder, _, files in os.walk(root):
        rel = Path(folder).relative_to(root).parts
        if len(rel) == ndim - 1:
            for f in files:
                if f.isdigit():
                    found.add(tuple(int(x) for x in rel) + (int(f),))
    return found


def _read(array, shape: tuple) -> tuple:
    """``(values, readable)``: the array's values and which chunks decoded; a damaged chunk
    (garbage bytes) reads as unreadable instead of failing the whole array."""
    try:
        return np.asarray(array[...]).reshape(shape), np.ones(shape, dtype=bool)
    except Exception:  # noqa: BLE001 - a damaged chunk; find which, one point at a time
        values = np.zeros(shape, dtype=array.dtype)
        ok = np.zeros(shape, dtype=bool)
        for index in np.ndindex(*shape):
            try:
                values[index] = array[index]
                ok[index] = True
            except Exception:  # noqa: BLE001
                pass
        return values, ok


def done_mask(group, shape: tuple, metrics=()) -> np.ndarray:
    """Boolean array of the points stored intact: ``done`` set, and every metric's and the
    seed's chunk present and readable. The chunks of every other point are deleted, so a point
    whose data went missing or were damaged is computed and written again from scratch."""
    path = Path(str(group.store.root))
    names = (*metrics, SEED, DONE)
    chunks = {name: {i for i in _chunk_indices(path, name, len(shape))
                     if all(j < n for j, n in zip(i, shape, strict=True))} for name in names}
    done, ok = _read(group[DONE], shape)
    mask = done.astype(bool) & ok
    for name in names[:-1]:
        _, readable = _read(group[name], shape)
        present = np.zeros(shape, dtype=bool)
        for index in chunks[name]:
            present[index] = True
        mask &= present & readable
    for name in names:
        for index in chunks[name]:
            if not mask[index]:
                (path / name / "c").joinpath(*map(str, index)).unlink(missing_ok=True)
    return mask


def write_points(group, results: list, metrics) -> None:
    """Write finished points ``[(index, {metric: value}, noise_seed), …]``: metrics, then done.

    Every chunk is written, NaN included (``write_empty_chunks``), so a stored point's chunks
    are all on disk and :func:`done_mask` can check them.
    """
    import zarr

    if not results:
        return
    index = tuple(np.array(axis) for axis in zip(*[r[0] for r in results], strict=True))
    scalar = len(results[0][0]) == 0
    with zarr.config.set({"array.write_empty_chunks": True}):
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
