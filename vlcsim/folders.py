"""Output folders that never mix runs: one writer at a time, a record of what vlcsim wrote, and
the provenance every output carries (used by sweeps, datasets, populations and videos).

Besides its own files a vlcsim output folder holds two hidden ones:

* ``.vlcsim.lock`` (:data:`LOCK`): an exclusive, non-blocking ``flock`` of the run writing the
  folder, with its pid inside. A second run into the same folder is refused with a one-line
  error naming the folder and the holder; the kernel drops the lock when the process dies, so a
  killed run never blocks the next one.
* ``.vlcsim-files.json`` (:data:`RECORD`): the *record*, written before the run's first file:
  the kind of output, a key of its config, and every name the run may write (explicit names,
  numbered series such as ``images/000000.png`` …, and private folders such as a sweep's
  journal). ``--overwrite`` removes exactly the recorded files (and the atomic writers'
  temporaries of them), never another one; a folder holding a file that is not recorded — a
  user's notes, a symlink put in place of a recorded folder, a folder of an older vlcsim — is
  refused with a one-line error naming that file, whatever the flags.

:func:`inside` keeps a manifest's paths inside its folder (validators use it: no ``..``, no
absolute path, no symlink out of the folder), :func:`unexpected_files` finds files a manifest
does not list (a stale frame), and :func:`provenance` is the package version and git revision
(:func:`git_revision`: ``None`` outside a git checkout of vlcsim, so also when installed).
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import importlib.metadata
import json
import os
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from vlcsim import __version__
from vlcsim.errors import ParameterError
from vlcsim.io import atomic_path, check_writable_folder

LOCK = ".vlcsim.lock"
RECORD = ".vlcsim-files.json"
#: The folder's own bookkeeping files (never a run's output, never foreign).
BOOKKEEPING = (LOCK, RECORD)
RECORD_FORMAT = "vlcsim-files"
RECORD_VERSION = 1
#: At most this many unexpected files are listed one per line by :func:`unexpected_files`.
LISTED = 20
_ZARR_TEMPORARY = re.compile(r"(.+)\.[0-9a-f]{32}\.partial")


# ----------------------------------------------------------------------------- the lock
class FolderLock:
    """An exclusive, non-blocking ``flock`` on ``<folder>/.vlcsim.lock`` (holds the writer's pid).

    Refused (one-line :class:`ParameterError` naming ``name`` = ``shown``) while another process
    holds it: "expected a folder no other vlcsim run is writing (pid N holds it)". The lock file
    is never followed through a symlink. Use as a context manager or call :meth:`release`.
    """

    def __init__(self, folder, name: str = "out", *, shown=None, what: str = "folder",
                 writer: str = "vlcsim run"):
        self.folder = Path(folder)
        shown = str(folder if shown is None else shown)
        try:
            self._fd = os.open(self.folder / LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as err:
            raise ParameterError(name, shown, f"a {what} whose lock file {LOCK} vlcsim can open "
                                 f"({err.strerror or type(err).__name__})") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            self._fd = None
            raise ParameterError(name, shown, f"a {what} no other {writer} is writing (pid "
                                 f"{holder} holds it)") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, str(os.getpid()).encode(), 0)

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


# ----------------------------------------------------------------------------- the record
@dataclass(frozen=True)
class Series:
    """Numbered names: ``pattern`` with its ``{}`` replaced by the indices ``i < grid`` joined by
    ``sep``, each zero-padded to ``width`` digits (0: written plainly), e.g.
    ``Series("images/{}.png", (4,), width=6)`` is ``images/000000.png`` … ``images/000003.png``."""

    pattern: str
    grid: tuple
    width: int = 0
    sep: str = "/"

    def __post_init__(self):
        if self.pattern.count("{}") != 1 or not self.grid:
            raise ValueError(f"bad series {self.pattern!r} {self.grid!r}")
        before, after = self.pattern.split("{}")
        index = re.escape(self.sep).join([r"(\d+)"] * len(self.grid))
        object.__setattr__(self, "_regex", re.compile(re.escape(before) + index
                                                      + re.escape(after)))

    def __contains__(self, name: str) -> bool:
        m = self._regex.fullmatch(name)
        if m is None:
            return False
        for digits, n in zip(m.groups(), self.grid, strict=True):
            plain = str(int(digits))
            if int(digits) >= n or digits != (plain.zfill(self.width) if self.width else plain):
                return False
        return True

    def to_dict(self) -> dict:
        return {"pattern": self.pattern, "grid": list(self.grid), "width": self.width,
                "sep": self.sep}


@dataclass(frozen=True)
class Record:
    """What a run writes into its folder: ``kind`` (e.g. ``"vlcsim-dataset"``), ``key`` (a
    fingerprint of its config, :func:`config_key`), explicit ``files``, numbered ``series`` and
    ``private`` folders (all of whose content is vlcsim's, e.g. a sweep's journal)."""

    kind: str
    key: str | None = None
    files: frozenset = frozenset()
    series: tuple = ()
    private: tuple = ()
    _names: dict = field(init=False, default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "files", frozenset(PurePosixPath(f).as_posix()
                                                    for f in self.files))
        by_dir: dict = {}
        for f in self.files:
            p = PurePosixPath(f)
            by_dir.setdefault(p.parent.as_posix(), set()).add(p.name)
        object.__setattr__(self, "_names", by_dir)

    def owns(self, name: str) -> bool:
        """Whether ``name`` (relative, POSIX) is one of the run's files, its bookkeeping or an
        atomic writer's temporary of one of them."""
        return self._owns(name) or self._temporary(name)

    def _owns(self, name: str) -> bool:
        if name in BOOKKEEPING or name in self.files or any(name in s for s in self.series):
            return True
        return any(name.startswith(d.rstrip("/") + "/") for d in self.private)

    def _temporary(self, name: str) -> bool:
        p = PurePosixPath(name)
        parent, base = p.parent, p.name
        if base.startswith("."):  # vlcsim.io.atomic_path: .NAME.XXXXXXXX[SUFFIX]
            for i in range(2, len(base)):
                if base[i] == "." and self._owns((parent / base[1:i]).as_posix()):
                    return True
        m = _ZARR_TEMPORARY.fullmatch(base)  # zarr's LocalStore: NAME-without-suffix.HEX.partial
        if m is not None:
            stem = m.group(1)
            if self._owns((parent / stem).as_posix()):
                return True
            return any(PurePosixPath(n).stem == stem
                       for n in self._names.get(parent.as_posix(), ()))
        return False

    def to_dict(self) -> dict:
        return {"format": RECORD_FORMAT, "version": RECORD_VERSION, "kind": self.kind,
                "key": self.key, "files": sorted(self.files),
                "series": [s.to_dict() for s in self.series], "private": list(self.private)}

    @classmethod
    def from_dict(cls, raw: dict) -> Record:
        return cls(kind=str(raw["kind"]), key=raw.get("key"), files=frozenset(raw["files"]),
                   series=tuple(Series(s["pattern"], tuple(int(n) for n in s["grid"]),
                                       int(s.get("width", 0)), str(s.get("sep", "/")))
                                for s in raw.get("series", ())),
                   private=tuple(str(d) for d in raw.get("private", ())))


def config_key(config) -> str:
    """SHA-256 of a config's canonical JSON (the record's ``key``)."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def read_record(folder) -> Record | None:
    """The folder's :class:`Record`, or None when it has none (or an unreadable one)."""
    try:
        raw = json.loads((Path(folder) / RECORD).read_text())
        if not isinstance(raw, dict) or raw.get("format") != RECORD_FORMAT:
            return None
        return Record.from_dict(raw)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def write_record(folder, record: Record) -> None:
    """Write the record (atomically)."""
    with atomic_path(Path(folder) / RECORD) as tmp:
        tmp.write_text(json.dumps(record.to_dict(), indent=1, sort_keys=True) + "\n")


def scan(folder) -> list[str]:
    """Every entry of ``folder`` that is not a directory (files, symlinks — also to directories,
    which are not followed — and anything else), relative POSIX paths, sorted."""
    root = Path(folder)
    out = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        here = Path(dirpath)
        out += [(here / n).relative_to(root).as_posix() for n in filenames]
        out += [(here / d).relative_to(root).as_posix() for d in dirnames
                if (here / d).is_symlink()]
    return sorted(out)


def foreign_files(folder, record: Record | None) -> list[str]:
    """The entries of ``folder`` vlcsim did not write (not in ``record``; all but the
    bookkeeping without one)."""
    record = record if record is not None else Record(kind="")
    return [n for n in scan(folder) if not record.owns(n)]


def check_owned(folder, record: Record | None, *, name: str = "out", what: str) -> None:
    """Refuse (one line naming the first file) a folder holding files vlcsim did not write."""
    foreign = foreign_files(folder, record)
    if foreign:
        more = f", and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        raise ParameterError(name, str(folder), f"{what} (it holds {foreign[0]!r}, which vlcsim "
                             f"did not write{more}; move it elsewhere or choose another folder)")


def remove_owned(folder, record: Record) -> int:
    """Delete every recorded file (and temporary) in ``folder``, then the directories left
    empty; never the bookkeeping, never a file the record does not name (symlinks are removed,
    not followed). Returns the number of files removed."""
    root = Path(folder)
    removed = 0
    for name in scan(root):
        if name not in BOOKKEEPING and record.owns(name):
            (root / name).unlink(missing_ok=True)
            removed += 1
    for dirpath, _, _ in sorted(os.walk(root, followlinks=False), key=lambda w: -len(w[0])):
        here = Path(dirpath)
        if here != root and not here.is_symlink() and not any(here.iterdir()):
            here.rmdir()
    return removed


class OutputFolder:
    """The output folder of one run, locked and checked (a context manager).

    Refused with a one-line error naming ``name``: a folder another run is writing; a folder
    holding a file vlcsim did not write (named); a folder holding a previous run's output,
    unless ``overwrite`` — or unless ``resume_key`` equals the previous record's key and the
    kind is the same (:attr:`state` ``"resume"``: a rerun of the same config completes it).
    Call :meth:`start` with the new run's :class:`Record` before its first file: with
    ``overwrite`` it first removes exactly the previous record's files.
    """

    def __init__(self, path, kind: str, *, name: str = "out", overwrite: bool = False,
                 resume_key: str | None = None):
        self.path, self.kind, self.name = Path(path), kind, name
        check_writable_folder(self.path, name=name)
        self.created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ParameterError(name, str(path), f"a folder vlcsim can create "
                                 f"({err.strerror or type(err).__name__})") from None
        what = f"a new or empty folder, or one holding only a vlcsim run's files, for a {kind}"
        # checked before the lock too, so that a refused folder gets no lock file
        check_owned(self.path, read_record(self.path), name=name, what=what)
        self.lock = FolderLock(self.path, name)
        try:
            self.previous = read_record(self.path)
            check_owned(self.path, self.previous, name=name, what=what)
            present = [n for n in scan(self.path) if n not in BOOKKEEPING]
            if not present:
                self.state = "new"
            elif resume_key is not None and self.previous.kind == kind \
                    and self.previous.key == resume_key:
                self.state = "resume"
            elif overwrite:
                self.state = "replace"
            else:
                other = " of another config" if self.previous.kind == kind else ""
                raise ParameterError(name, str(path), f"a folder without a previous run's "
                                     f"output (it holds a {self.previous.kind}{other}: pass "
                                     f"--overwrite to replace it)")
        except BaseException:
            self.release(failed=True)
            raise

    def start(self, record: Record) -> None:
        """Remove the previous run's files (when replacing), then write ``record``."""
        if self.state == "replace":
            remove_owned(self.path, self.previous)
        write_record(self.path, record)
        self.previous, self.state = record, "resume" if self.state == "resume" else "new"

    def release(self, *, failed: bool = False) -> None:
        """Release the lock; after a failed run, remove the folder again if this run created it
        and wrote nothing into it."""
        if failed and self.created and self.lock._fd is not None \
                and set(scan(self.path)) <= set(BOOKKEEPING):
            for name in BOOKKEEPING:
                (self.path / name).unlink(missing_ok=True)
            self.path.rmdir()
        self.lock.release()

    def __enter__(self):
        return self

    def __exit__(self, kind, *exc):
        self.release(failed=kind is not None)


# ----------------------------------------------------------------------------- validation
def inside(folder, rel, *, what: str = "path") -> Path:
    """``folder / rel`` if ``rel`` is a relative path that stays inside ``folder`` once symlinks
    are resolved; else a one-line :class:`ParameterError` (``..``, an absolute path, a symlink out
    of the folder, not a string)."""
    if not isinstance(rel, str) or not rel or "\x00" in rel:
        raise ParameterError(what, rel, "a relative path inside the folder (a non-empty string)")
    p = PurePosixPath(rel)
    if p.is_absolute() or rel.startswith("\\") or ".." in p.parts or "\\" in rel:
        raise ParameterError(what, rel, "a relative path inside the folder (no '..', not "
                             "absolute)")
    root = Path(folder).resolve()
    if not (root / rel).resolve().is_relative_to(root):
        raise ParameterError(what, rel, "a path inside the folder (a symlink leads out of it)")
    return Path(folder) / p


def unexpected_files(folder, expected) -> list[str]:
    """Problems (one line each, at most :data:`LISTED` and a count) for every entry of ``folder``
    that is neither in ``expected`` (relative POSIX paths) nor bookkeeping: a stale frame of an
    earlier run, a foreign file, a symlink in place of a folder."""
    expected = {PurePosixPath(e).as_posix() for e in expected}
    extra = [n for n in scan(folder) if n not in expected and n not in BOOKKEEPING]
    lines = [f"{n}: not in the manifest (a stale or foreign file)" for n in extra[:LISTED]]
    if len(extra) > LISTED:
        lines.append(f"… and {len(extra) - LISTED} more files not in the manifest")
    return lines


# ----------------------------------------------------------------------------- provenance
def package_version(package: str) -> str:
    """The installed version of ``package`` (``"not installed"``)."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


@functools.lru_cache(maxsize=8)
def git_revision(package_dir: str | None = None) -> str | None:
    """Commit of the git checkout vlcsim runs from (``+dirty`` if tracked files are modified), or
    ``None`` when it does not run from one (installed, or a copy inside another project's
    checkout: the package's ``__init__.py`` must be tracked there). Needs no checkout path:
    ``git -C <package dir>``; read-only (``--no-optional-locks``)."""
    here = Path(package_dir) if package_dir else Path(__file__).resolve().parent

    def git(*args):
        return subprocess.run(["git", "--no-optional-locks", "-C", str(here), *args],
                              capture_output=True, text=True, timeout=10)

    try:
        if git("ls-files", "--error-unmatch", "--", "__init__.py").returncode != 0:
            return None
        rev = git("rev-parse", "HEAD")
        if rev.returncode != 0 or not rev.stdout.strip():
            return None
        status = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return rev.stdout.strip() + ("+dirty" if status.stdout.strip() else "")


def provenance() -> dict:
    """``{"vlcsim_version", "git_revision"}`` of this run (the revision None outside a
    checkout)."""
    return {"vlcsim_version": __version__, "git_revision": git_revision()}
