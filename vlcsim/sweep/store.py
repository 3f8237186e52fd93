"""The sweep result store: one ``xarray.Dataset`` in Zarr, chunked along the swept axes.

Created up front with every coordinate, unit and provenance attribute and the fixed inputs as
scalar coordinates (``ds.iso``), metadata only, under a temporary name renamed into place once
complete (a kill during creation leaves no half-made store). Each variable is chunked in blocks of
about ``[sweep] chunk_points`` points (default
:data:`~vlcsim.sweep.config.CHUNK_POINTS`) in the order the engine finishes them (:func:`chunk_shape`), so a
store holds O(points / 10⁴) files. Finished points go at once to a per-chunk journal
(:class:`PointWriter`) and a chunk is written as a whole when its last point arrives, by the one
process that holds the lock, so no two writers ever touch a chunk; the SHA-256 of each of its
files is then appended to ``.vlcsim-checksums``. A killed sweep keeps every point whose journal
record is whole; a resumed one recomputes every other point, and every point of a chunk whose
data are missing, unreadable or differ from their recorded checksum (a flipped byte that still
decodes included). Attributes hold no timestamps and values are stored bit for bit: a resumed
store equals an uninterrupted one.

One writer at a time: the writer holds an exclusive ``flock`` on ``.vlcsim.lock`` inside the
store (:class:`vlcsim.folders.FolderLock`, taken before the store appears under its name), so a
second sweep into the same store — new, resumed or overwritten — is refused instead of
interleaving its points. Only a store whose root attributes say ``format = "vlcsim-sweep"`` is
ever resumed or overwritten, and only if every file in it is one vlcsim recorded at creation
(``.vlcsim-files.json``, :class:`vlcsim.folders.Record`): ``--overwrite`` removes exactly those,
so a forged ``zarr.json`` beside a user's files deletes nothing.
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import warnings
import zlib
from pathlib import Path

import numpy as np

from vlcsim import __version__
from vlcsim.errors import ParameterError
from vlcsim.folders import (
    BOOKKEEPING,
    LOCK,
    RECORD,
    FolderLock,
    Record,
    Series,
    foreign_files,
    git_revision,
    package_version,
    read_record,
    remove_owned,
    scan,
    write_record,
)
from vlcsim.io import atomic_path
from vlcsim.sweep.config import CHUNK_POINTS, SweepConfig, sweep_camera
from vlcsim.sweep.metrics import METRICS
from vlcsim.sweep.parameters import PARAMETERS

FORMAT = "vlcsim-sweep"
FORMAT_VERSION = 3  # 3: file record and chunk checksums
DONE = "done"
SEED = "noise_seed"
JOURNAL = ".vlcsim-journal"
CHECKSUMS = ".vlcsim-checksums"
_JOURNAL_NAME = re.compile(r"^(c|\d+(-\d+)*)\.bin$")


def provenance(config: SweepConfig) -> dict:
    """Attributes describing how the store was made (JSON-ready, deterministic)."""
    from vlcsim.variant import choose_variant

    return {
        "format": FORMAT, "format_version": FORMAT_VERSION, "title": config.name,
        "vlcsim_version": __version__, "mitsuba_version": package_version("mitsuba"),
        "drjit_version": package_version("drjit"), "variant": choose_variant(),
        "git_revision": git_revision(), "seed": config.seed,
        "render_seed": config.fixed.get("render_seed", config.seed),
        "noise_seed_rule": "the 'seed' parameter if swept/fixed, else SeedSequence([seed, "
                           "crc32(point parameters)])",
        "scene": config.scene, "led": config.led, "camera": sweep_camera(config).to_dict(),
        "fixed": dict(config.fixed), "detect": dict(config.detect), "config": config.to_dict(),
        "metrics": list(config.metrics),
    }


def create_store(path, config: SweepConfig) -> None:
    """Write the empty store (coordinates, units, provenance; no data chunks yet) at ``path``.

    Only metadata and the coordinates' values are written: an unwritten chunk reads as the fill
    value (NaN for metrics, 0 for ``done`` and the seed), so creating a large store costs no
    per-chunk work. The fixed parameters are scalar coordinates with their units (``ds.iso``,
    ``ds.spp``).

    The files are those that ``xarray.Dataset.to_zarr(..., compute=False)`` writes for the
    Dataset of the coordinates and lazy fill-valued variables (xarray's CF encoding: a
    ``coordinates`` attribute naming the scalar coordinates, NaN fill value and ``_FillValue``
    on floating-point arrays; consolidated metadata), byte for byte
    (``tests/sweep/test_store.py``), made with zarr alone: importing xarray, pandas and Dask
    took most of the sweep's start-up.
    """
    import zarr

    dims = tuple(config.axes)
    chunks, _ = store_chunks(config)
    coords = []  # (name, values, dims, attributes): written with their values
    for name, values in config.axes.items():
        p = PARAMETERS[name]
        coords.append((name, np.array(values, dtype=object if p.kind == "str" else None), (name,),
                       {"units": p.unit, "long_name": p.description, "level": p.level}))
    for name, value in config.fixed.items():
        p = PARAMETERS[name]
        coords.append((name, np.array(value, dtype=object if p.kind == "str" else None), (),
                       {"units": p.unit, "long_name": p.description, "level": p.level,
                        "fixed": 1}))
    scalars = {"coordinates": " ".join(sorted(config.fixed))} if config.fixed else {}
    data = [(m, np.float64, {"units": METRICS[m].unit, "long_name": METRICS[m].description})
            for m in config.metrics]  # (name, dtype, attributes): metadata only
    data.append((SEED, np.int64, {"units": "1", "long_name": "sensor-noise seed of the point"}))
    data.append((DONE, np.uint8, {"units": "1", "long_name": "1 once the point is stored"}))

    def create(group, name, *, shape, dtype, chunks, dims, attrs):
        dtype = np.dtype(dtype)
        fill = np.nan if dtype.kind == "f" else None  # xarray: NaN for floats, else zarr's
        if fill is not None:
            attrs = {**attrs, "_FillValue": base64.standard_b64encode(
                np.array(fill, dtype=dtype).tobytes()).decode()}
        array = group.create(name, shape=shape, dtype=str if dtype.kind == "O" else dtype,
                             fill_value=fill, chunks=chunks, dimension_names=dims,
                             overwrite=True, config={})
        array.attrs.put(attrs)
        return array

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zarr 3: string dtypes / consolidated metadata notes
        group = zarr.open_group(str(path), mode="w")
        group.attrs.put({k: _attr_value(v) for k, v in provenance(config).items()})
        for name, dtype, attrs in data:
            create(group, name, shape=config.shape, dtype=dtype, chunks=chunks, dims=dims,
                   attrs={**attrs, **scalars})
        for name, values, var_dims, attrs in coords:
            create(group, name, shape=values.shape, dtype=values.dtype, chunks="auto",
                   dims=var_dims, attrs=attrs)[...] = values
        zarr.consolidate_metadata(group.store, zarr_format=3)


def _attr_value(value):
    """An attribute value as xarray encodes it for Zarr (NumPy arrays and scalars → Python)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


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


class StoreLock(FolderLock):
    """The sweep's :class:`~vlcsim.folders.FolderLock` on ``<store>/.vlcsim.lock``: "expected a
    store no other sweep is writing (pid N holds it)" while another holds it."""

    def __init__(self, store, out):
        super().__init__(store, "out", shown=out, what="store", writer="sweep")


def store_chunks(config: SweepConfig) -> tuple:
    """``(chunk shape, chunk grid)`` of the store's variables."""
    positions = [tuple(config.axes).index(k) for k in config.render_axes]
    chunks = chunk_shape(tuple(config.shape), positions, config.chunk_points)
    return chunks, tuple(-(-n // c) for n, c in zip(config.shape, chunks, strict=True))


def store_record(path: Path, config: SweepConfig) -> Record:
    """The files a store of ``config`` may hold: what :func:`create_store` wrote at ``path``,
    every chunk file of the data variables, the checksum log and the journal folder."""
    _, grid = store_chunks(config)
    files = {n for n in scan(path) if n not in BOOKKEEPING} | {CHECKSUMS}
    series = []
    for name in (*config.metrics, SEED, DONE):
        if grid:
            series.append(Series(name + "/c/{}", grid))
        else:
            files.add(f"{name}/c")
    return Record(kind=FORMAT, files=frozenset(files), series=tuple(series), private=(JOURNAL,))


def _new_store(path: Path, config: SweepConfig) -> tuple:
    """Create the store under a temporary name beside ``path``, lock it, record its files and
    rename it into place.

    Refused (one-line error) if ``path`` appeared meanwhile: the rename never replaces a folder
    that is not empty. Returns ``(group, lock)``.
    """
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.creating-{os.getpid()}-"))
    try:
        create_store(tmp, config)  # (mode "w" empties the folder: the lock comes after)
        lock = StoreLock(tmp, path)
        write_record(tmp, store_record(tmp, config))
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


def _check_owned(path: Path, action: str) -> Record:
    """The store's record, if every file in it is one vlcsim recorded; else a one-line error
    naming the first other file (nothing is touched)."""
    record = read_record(path)
    if record is not None and record.kind != FORMAT:
        record = None
    foreign = foreign_files(path, record)
    if foreign or record is None:
        more = f", and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        held = f"it holds {foreign[0]!r}, which vlcsim did not write{more}" if foreign \
            else "it has no record of its files"
        why = f"; no {RECORD}: made by an older vlcsim, or not by vlcsim" if record is None \
            else ""
        raise ParameterError("out", str(path), f"a vlcsim sweep store to {action} ({held}{why};"
                             " remove or move it yourself)")
    return record


def open_store(path, config: SweepConfig, *, resume: bool, overwrite: bool) -> tuple:
    """Create the store (or reopen it with ``resume``, replace it with ``overwrite``).

    Returns ``(group, lock)``: the zarr group and the writer's :class:`StoreLock` (release it
    when done). Every refusal is a one-line :class:`ParameterError` naming ``out``. A store is
    resumed or replaced only if it holds nothing but the files vlcsim recorded in it;
    ``overwrite`` deletes exactly those.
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
            _check_owned(path, "--resume")  # before the lock too: a refused folder gets no lock
            lock = StoreLock(path, path)
            try:
                _check_owned(path, "--resume")
                group = _open(path)
                stored = json.dumps(group.attrs.get("config"), sort_keys=True)
            except ParameterError:
                lock.release()
                raise
            except Exception as err:  # noqa: BLE001 - any decoding failure of a damaged store
                lock.release()
                raise ParameterError("out", str(path), f"an intact vlcsim sweep store "
                                     f"({type(err).__name__})") from None
            if stored != json.dumps(config.to_dict(), sort_keys=True) \
                    or group.attrs.get("format_version") != FORMAT_VERSION:
                lock.release()
                raise ParameterError("out", str(path), "a store made by the same config to "
                                     "--resume (or --overwrite it)")
            return group, lock
        if not overwrite:
            raise ParameterError("out", str(path), "a path that does not exist yet (or pass "
                                 "--resume / --overwrite)")
        _check_owned(path, "--overwrite")  # before the lock too: a refused folder gets no lock
        old = StoreLock(path, path)  # refuse to replace a store another sweep is writing
        try:
            remove_owned(path, _check_owned(path, "--overwrite"))
            (path / RECORD).unlink(missing_ok=True)
            (path / LOCK).unlink(missing_ok=True)
            path.rmdir()  # only the recorded files were there: it is empty now
        finally:
            old.release()
        return _new_store(path, config)
    except PermissionError as err:
        raise ParameterError("out", str(path), f"a writable location ({err.strerror or err})") \
            from None
    except OSError as err:
        raise ParameterError("out", str(path), f"a writable store path "
                             f"({err.strerror or type(err).__name__})") from None


def chunk_shape(shape: tuple, render_positions, target: int | None = None) -> tuple:
    """Chunk shape of the store's variables: about ``target`` (:data:`CHUNK_POINTS`) points, in
    the order the engine finishes them.

    The non-render axes come first, innermost first, at full length while they fit (a render
    group's points run in C order over them); only when a whole group fits in ``target`` do the
    render axes, innermost first, extend the chunk over consecutive groups. So the chunks fill
    one or two at a time and few are ever open.
    """
    target = CHUNK_POINTS if target is None else target
    chunk, size = [1] * len(shape), 1
    order = [p for p in reversed(range(len(shape))) if p not in render_positions] + \
        [p for p in reversed(range(len(shape))) if p in render_positions]
    for p in order:
        chunk[p] = min(shape[p], max(1, target // size))
        size *= chunk[p]
        if chunk[p] < shape[p]:
            break
    return tuple(chunk)


def _journal_dtype(metrics: int) -> np.dtype:
    return np.dtype([("index", "<i8"), ("seed", "<i8"), ("values", "<f8", (metrics,)),
                     ("crc", "<u4")])


class PointWriter:
    """Stores finished points: a journal record at once, the chunks when they are complete.

    ``add(results)`` appends each point (flat index, noise seed, metric values, CRC-32) to the
    journal of its chunk (``.vlcsim-journal/<chunk>.bin``) and to an in-memory buffer; when every
    point of a chunk is in, the chunk is written (metrics, seed, then ``done``) and its journal
    deleted; the SHA-256 of each of the chunk's files goes to ``.vlcsim-checksums`` before the
    journal is deleted. With ``resume=True`` the store is scanned first: a chunk is *stored* when
    every variable's chunk file is present, has the SHA-256 recorded for it, decodes and
    ``done`` is all 1 (else all its files are deleted and its points computed again — a chunk
    that fails its checksum is also reported in a warning and in :attr:`damaged`), and the
    intact journal records of the other chunks (a record cut short or garbled by a kill is
    dropped) are loaded back. :attr:`done` marks the points stored either way.
    """

    def __init__(self, group, config: SweepConfig, *, resume: bool):
        self.group, self.metrics = group, tuple(config.metrics)
        self.shape = tuple(config.shape)
        self.path = Path(str(group.store.root))
        self.chunks = tuple(group[DONE].chunks)
        self.grid = tuple(-(-n // c) for n, c in zip(self.shape, self.chunks, strict=True))
        self.dtype = _journal_dtype(len(self.metrics))
        self.journal = self.path / JOURNAL
        self.buffers: dict = {}
        self._files: dict = {}
        self.done = np.zeros(self.shape, dtype=bool)
        self.damaged: list = []  # (variable, chunk key) of chunks that failed their checksum
        self.checksums: dict = {}  # (chunk key, variable) → SHA-256 of its stored bytes
        if resume:
            self._scan()
        else:
            self.journal.mkdir(exist_ok=True)
            self._log = open(self.path / CHECKSUMS, "a")  # noqa: SIM115 - closed in close()

    def _region(self, coords: tuple) -> tuple:
        return tuple(slice(i * c, min((i + 1) * c, n))
                     for i, c, n in zip(coords, self.chunks, self.shape, strict=True))

    def _chunk_file(self, name: str, coords: tuple) -> Path:
        return (self.path / name / "c").joinpath(*map(str, coords))

    @staticmethod
    def _key(coords: tuple) -> str:
        return "-".join(map(str, coords)) or "c"

    def _intact(self, coords: tuple, recorded: dict) -> bool:
        region, key = self._region(coords), self._key(coords)
        try:
            for name in (*self.metrics, SEED, DONE):
                f = self._chunk_file(name, coords)
                if not f.is_file() or (key, name) not in recorded:
                    return False
                if hashlib.sha256(f.read_bytes()).hexdigest() != recorded[key, name]:
                    self.damaged.append((name, key))
                    return False
                values = np.asarray(self.group[name][region])
            return bool((values == 1).all())
        except Exception:  # noqa: BLE001 - any decoding failure of a damaged chunk
            return False

    def _read_checksums(self) -> dict:
        """``{(chunk key, variable): sha256}`` from the log (later lines win; a line cut by a
        kill or otherwise malformed is ignored)."""
        recorded = {}
        try:
            lines = (self.path / CHECKSUMS).read_text(errors="replace").splitlines()
        except OSError:
            return recorded
        for line in lines:
            parts = line.split(" ")
            if len(parts) == 3 and re.fullmatch(r"[0-9a-f]{64}", parts[2]):
                recorded[parts[0], parts[1]] = parts[2]
        return recorded

    def _scan(self) -> None:
        recorded = self._read_checksums()
        for coords in np.ndindex(*self.grid):
            if self._intact(coords, recorded):
                self.done[self._region(coords)] = True
                key = self._key(coords)
                self.checksums.update({(key, n): recorded[key, n]
                                       for n in (*self.metrics, SEED, DONE)})
            else:
                for name in (*self.metrics, SEED, DONE):
                    self._chunk_file(name, coords).unlink(missing_ok=True)
        if self.damaged:
            name, key = self.damaged[0]
            warnings.warn(f"{self.path}: {len(self.damaged)} chunk(s) differ from their recorded "
                          f"SHA-256 (first: {name} chunk {key}); their points are computed again",
                          stacklevel=3)
        with atomic_path(self.path / CHECKSUMS) as tmp:  # only the intact chunks' lines
            tmp.write_text("".join(f"{k} {n} {h}\n" for (k, n), h in self.checksums.items()))
        self._log = open(self.path / CHECKSUMS, "a")  # noqa: SIM115 - closed in close()
        self.journal.mkdir(exist_ok=True)
        for file in sorted(self.journal.iterdir()):
            coords = tuple(int(x) for x in file.stem.split("-")) \
                if _JOURNAL_NAME.match(file.name) and file.stem != "c" else ()
            if not _JOURNAL_NAME.match(file.name) or len(coords) != len(self.grid) \
                    or any(c >= g for c, g in zip(coords, self.grid, strict=True)) \
                    or self.done[self._region(coords)].all():
                file.unlink()
                continue
            records = self._read_journal(file)
            if coords:
                records = records[self._chunk_of(records) == np.ravel_multi_index(coords, self.grid)]
            with atomic_path(file) as tmp:  # only the intact records, so appends stay aligned
                records.tofile(tmp)
            self._buffer(coords, records)

    def _read_journal(self, file: Path) -> np.ndarray:
        raw = file.read_bytes()
        whole = len(raw) // self.dtype.itemsize * self.dtype.itemsize  # a cut record: dropped
        records = np.frombuffer(raw[:whole], dtype=self.dtype)
        body = self.dtype.itemsize - 4
        ok = [zlib.crc32(raw[i * self.dtype.itemsize:i * self.dtype.itemsize + body]) == r
              for i, r in enumerate(records["crc"])]
        records = records[np.array(ok, dtype=bool)] if records.size else records
        inside = (records["index"] >= 0) & (records["index"] < math.prod(self.shape))
        return records[inside].copy()

    def _chunk_of(self, records: np.ndarray) -> np.ndarray:
        """Flat chunk number of each record (0 for a store without axes)."""
        if not self.shape:
            return np.zeros(len(records), dtype=np.int64)
        points = np.unravel_index(records["index"], self.shape)
        return np.ravel_multi_index(tuple(p // c for p, c in zip(points, self.chunks, strict=True)),
                                    self.grid)

    def _buffer(self, coords: tuple, records: np.ndarray) -> None:
        region = self._region(coords)
        buf = self.buffers.get(coords)
        if buf is None:
            block = tuple(s.stop - s.start for s in region)
            buf = self.buffers[coords] = {
                "values": np.full((len(self.metrics), *block), np.nan),
                "seed": np.zeros(block, dtype=np.int64), "filled": np.zeros(block, dtype=bool)}
        points = np.unravel_index(records["index"], self.shape)
        local = tuple(p - s.start for p, s in zip(points, region, strict=True))
        buf["values"][(slice(None), *local)] = records["values"].T
        buf["seed"][local] = records["seed"]
        buf["filled"][local] = True
        self.done[points] = True
        if buf["filled"].all():
            self._write_chunk(coords)

    def _write_chunk(self, coords: tuple) -> None:
        import zarr

        buf, region = self.buffers.pop(coords), self._region(coords)
        with zarr.config.set({"array.write_empty_chunks": True}):
            for m, values in zip(self.metrics, buf["values"], strict=True):
                self.group[m][region] = values
            self.group[SEED][region] = buf["seed"]
            self.group[DONE][region] = np.ones(buf["filled"].shape, dtype=np.uint8)
        key = self._key(coords)
        lines = []
        for name in (*self.metrics, SEED, DONE):
            digest = hashlib.sha256(self._chunk_file(name, coords).read_bytes()).hexdigest()
            self.checksums[key, name] = digest
            lines.append(f"{key} {name} {digest}\n")
        self._log.write("".join(lines))
        self._log.flush()  # before the journal goes: a chunk without its checksums is redone
        f = self._files.pop(coords, None)
        if f is not None:
            f.close()
        self._journal_file(coords).unlink(missing_ok=True)

    def _journal_file(self, coords: tuple) -> Path:
        return self.journal / (self._key(coords) + ".bin")

    def add(self, results: list) -> None:
        """Store finished points ``[(index, {metric: value}, noise_seed), …]``."""
        if not results:
            return
        records = np.zeros(len(results), dtype=self.dtype)
        records["index"] = [np.ravel_multi_index(r[0], self.shape) if self.shape else 0
                            for r in results]
        records["seed"] = [r[2] for r in results]
        records["values"] = [[r[1][m] for m in self.metrics] for r in results]
        body = self.dtype.itemsize - 4
        raw = records.tobytes()
        records["crc"] = [zlib.crc32(raw[i * self.dtype.itemsize:i * self.dtype.itemsize + body])
                          for i in range(len(records))]
        chunk_of = self._chunk_of(records)
        for flat in sorted(set(chunk_of.tolist())):
            mine = records[chunk_of == flat]
            coords = tuple(int(x) for x in np.unravel_index(flat, self.grid)) if self.shape else ()
            f = self._files.get(coords)
            if f is None:
                f = self._files[coords] = open(self._journal_file(coords), "ab")  # noqa: SIM115
            f.write(mine.tobytes())
            f.flush()
            self._buffer(coords, mine)

    def close(self) -> None:
        """Close the journal files (a finished sweep leaves no journal behind)."""
        for f in self._files.values():
            f.close()
        self._files.clear()
        self._log.close()
        if not self.buffers and self.journal.is_dir() and not any(self.journal.iterdir()):
            self.journal.rmdir()
