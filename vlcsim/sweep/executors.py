"""Executors with one interface: local processes (default), Dask distributed, or in-process.

The engine calls the same methods whatever runs the work (``render`` — a basis-render task —,
``submit``, ``wait_first``, ``share`` — turn a finished task's result into an argument for later
tasks — and ``close``); ``renders_here`` says whether ``render`` runs in this process:

* :class:`LocalExecutor` (default): a ``spawn`` process pool sized to the cores (``spawn``, not
  ``fork``, so no worker inherits a half-initialised Dr.Jit). The workers start at once and
  import the point pipeline (numpy, SciPy, OpenCV, sensor, detector — never Mitsuba) while this
  process renders the basis images (Mitsuba uses every core anyway). Shared objects (basis
  images) go to a temporary pickle file that each worker reads once and caches. Workers die
  with their parent (``PR_SET_PDEATHSIG`` on Linux, else a parent-pid watchdog), and the
  temporary folder of a sweep that was killed is removed by the next one.
* :class:`DaskExecutor`: a ``distributed.Client`` on a scheduler address (or a Client); render
  tasks run on the cluster and a shared result stays there as a future that Dask moves to the
  workers that need it.
* :class:`SerialExecutor`: in this process (``workers=0``), for debugging and small runs.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import multiprocessing
import os
import pickle
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections import OrderedDict
from pathlib import Path

from vlcsim.errors import ParameterError, check_int
from vlcsim.sweep.store import pid_alive

_SHARED_CACHE: OrderedDict = OrderedDict()
_SHARED_CACHE_SIZE = 4
TEMP_PREFIX = "vlcsim-sweep-"
PR_SET_PDEATHSIG = 1


def resolve_shared(handle):
    """The object behind a shared handle (a pickle path for local workers, else the object)."""
    if not isinstance(handle, SharedFile):
        return handle
    obj = _SHARED_CACHE.get(handle.path)
    if obj is None:
        with open(handle.path, "rb") as f:
            obj = pickle.load(f)
        _SHARED_CACHE[handle.path] = obj
        while len(_SHARED_CACHE) > _SHARED_CACHE_SIZE:
            _SHARED_CACHE.popitem(last=False)
    return obj


class SharedFile:
    """Handle of an object pickled to a file that worker processes load once."""

    def __init__(self, path: str):
        self.path = path


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker when the sweep's process ends, even by SIGKILL."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
            if os.getppid() != parent_pid:  # the parent died before the call
                os._exit(1)
            return

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="vlcsim-parent-watchdog").start()


def clean_stale_temp() -> None:
    """Remove temporary folders (``vlcsim-sweep-PID-*``) of sweeps whose process is gone."""
    for tmp in Path(tempfile.gettempdir()).glob(TEMP_PREFIX + "*-*"):
        pid = tmp.name[len(TEMP_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and not pid_alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True)


def _import_pipeline() -> None:
    """Import what point tasks need (not Mitsuba), so the first task does not pay for it."""
    import cv2  # noqa: F401

    import vlcsim.detect  # noqa: F401
    import vlcsim.render  # noqa: F401  (compose; Mitsuba itself is imported lazily)
    import vlcsim.sensor  # noqa: F401
    import vlcsim.sweep.metrics  # noqa: F401


def _finished(fn, *args) -> concurrent.futures.Future:
    """``fn(*args)`` run now, in this process, as a finished future."""
    future = concurrent.futures.Future()
    try:
        future.set_result(fn(*args))
    except BaseException as err:  # re-raised by future.result()
        future.set_exception(err)
    return future


def _render_to_file(path: str, threads: int, fn, *args) -> SharedFile:
    """Worker task: set Dr.Jit's thread count, run the render ``fn(*args)``, pickle its result to
    ``path`` (the parent never holds the basis images) and return the handle."""
    from vlcsim.variant import mitsuba

    mitsuba()
    import drjit as dr

    if dr.thread_count() != threads:
        dr.set_thread_count(threads)
    obj = fn(*args)
    partial = path + ".partial"
    with open(partial, "wb") as f:
        pickle.dump(obj, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(partial, path)
    return SharedFile(path)


class SerialExecutor:
    """Runs each task at submission, in this process."""

    workers = 1
    name = "serial"
    renders_here = True
    render_slots = 1

    def release(self, handle):
        pass

    def submit(self, fn, *args):
        return _finished(fn, *args)

    render = submit

    def share(self, future):
        return future.result()

    def wait_first(self, pending):
        return set(pending)

    def close(self):
        pass


class LocalExecutor:
    """A pool of ``workers`` spawned processes (default: one per core), started at once.

    Basis renders run in this process (``render_workers=False``, the default: Mitsuba's LLVM
    backend uses every core, and the workers never import it), or with ``render_workers=True``
    in the pool, each worker's Dr.Jit limited to ``cores / workers`` threads, so many render
    groups (pose-heavy sweeps, datasets) render side by side. A worker that rendered keeps one
    scene and one basis at a time (bounded memory); the basis goes to a temporary file.
    """

    name = "local"

    def __init__(self, workers: int | None = None, render_workers: bool = False):
        self.workers = check_int("workers", workers or os.cpu_count() or 1, 1, 1024)
        self.renders_here = not render_workers
        self.render_slots = 1 if self.renders_here else self.workers
        self.render_threads = max(1, (os.cpu_count() or 1) // self.workers)
        clean_stale_temp()
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_die_with_parent, initargs=(os.getpid(),))
        self._tmp = tempfile.TemporaryDirectory(prefix=f"{TEMP_PREFIX}{os.getpid()}-")
        self._count = 0
        for _ in range(self.workers):  # spawn the workers and import the pipeline there now
            self._pool.submit(_import_pipeline)

    def submit(self, fn, *args):
        return self._pool.submit(fn, *args)

    def _next_path(self) -> str:
        self._count += 1
        return str(Path(self._tmp.name) / f"shared{self._count}.pickle")

    def render(self, fn, *args):
        """A render task: here (Mitsuba uses every core) or, with ``render_workers``, in a worker
        that writes the basis to a temporary file."""
        if self.renders_here:
            return _finished(fn, *args)
        return self._pool.submit(_render_to_file, self._next_path(), self.render_threads, fn, *args)

    def share(self, future):
        obj = future.result()
        if isinstance(obj, SharedFile):
            return obj
        path = self._next_path()
        with open(path, "wb") as f:
            pickle.dump(obj, f, protocol=pickle.HIGHEST_PROTOCOL)
        return SharedFile(path)

    def release(self, handle):
        """Delete a shared file once no task needs it (disk stays bounded on long sweeps)."""
        Path(handle.path).unlink(missing_ok=True)

    def wait_first(self, pending):
        done, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
        return done

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._tmp.cleanup()


class DaskExecutor:
    """Tasks on a Dask distributed cluster (``address`` string, Client, or cluster object).

    Render tasks go only to the workers that can import Mitsuba (found once at start); point
    tasks go to any worker. A cluster without Mitsuba on any worker is a one-line error.
    """

    name = "dask"
    renders_here = False

    def __init__(self, scheduler):
        import distributed

        self._own = not isinstance(scheduler, distributed.Client)
        try:
            self.client = scheduler if not self._own else distributed.Client(scheduler)
        except (OSError, TimeoutError, ValueError) as err:
            raise ParameterError("scheduler", str(scheduler),
                                 f"the address of a running Dask scheduler ({err})") from None
        self.workers = max(1, sum(self.client.nthreads().values()))
        found = self.client.run(_has_mitsuba)
        self.render_workers = sorted(w for w, ok in found.items() if ok)
        if not self.render_workers:
            if self._own:
                self.client.close()
            raise ParameterError("scheduler", str(scheduler), "a cluster with Mitsuba installed "
                                 "on at least one worker (none of its workers can import it)")
        self.render_slots = len(self.render_workers)

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def render(self, fn, *args):
        return self.client.submit(fn, *args, pure=False, workers=self.render_workers,
                                  allow_other_workers=False)

    def release(self, handle):
        pass  # the future is dropped with its group; Dask frees the result then

    def share(self, future):
        future.result()  # raise a failed render here
        return future  # stays on the cluster; Dask moves it to the workers that need it

    def wait_first(self, pending):
        import distributed

        done, _ = distributed.wait(list(pending), return_when="FIRST_COMPLETED")
        return set(done)

    def close(self):
        if self._own:
            self.client.close()


def _has_mitsuba() -> bool:
    """Whether this (Dask worker) process can import Mitsuba (not imported here)."""
    import importlib.util

    return importlib.util.find_spec("mitsuba") is not None


def make_executor(*, scheduler=None, workers: int | None = None, render_workers: bool = False):
    """The Dask executor when ``scheduler`` is given, else local processes (serial if 0), which
    render in this process or (``render_workers``) in the pool."""
    if scheduler is not None:
        return DaskExecutor(scheduler)
    if workers == 0:
        return SerialExecutor()
    return LocalExecutor(workers, render_workers=render_workers)
