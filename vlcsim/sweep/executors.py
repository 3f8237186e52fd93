"""Executors with one interface: local processes (default), Dask distributed, or in-process.

The engine calls the same methods whatever runs the work (``render`` — a basis-render task —,
``submit``, ``wait_first``, ``share`` — turn a finished task's result into an argument for later
tasks — and ``close``); ``renders_here`` says whether ``render`` runs in this process:

* :class:`LocalExecutor` (default): a process pool sized to the cores, whose workers are forks
  of a clean fork server (``forkserver``, not ``fork``: no worker inherits this process's
  threads or a half-initialised Dr.Jit; ``spawn`` where there is none). The server imports the
  point pipeline (numpy, SciPy, OpenCV, sensor, detector — never Mitsuba,
  :data:`WORKER_MODULES`) once, and every worker inherits it, instead of each importing it
  again; they start at once, while this process creates the store and renders the basis
  images (Mitsuba uses every core anyway). A worker gets this process's environment and
  ``sys.path``, as a spawned one would; one that imported vlcsim from elsewhere (a fork server
  started with another path) makes the pool start again with ``spawn``. Shared objects (basis
  images) go to a temporary pickle file that each worker reads once and caches. Workers die
  with their parent (a thread waits on the parent's sentinel; ``PR_SET_PDEATHSIG`` too when
  the sweep's process is the worker's parent), and the temporary folder of a sweep that was
  killed is removed by the next one.
* :class:`DaskExecutor`: a ``distributed.Client`` on a scheduler address (or a Client); render
  tasks run on the cluster and a shared result stays there as a future that Dask moves to the
  workers that need it.
* :class:`SerialExecutor`: in this process (``workers=0``), for debugging and small runs.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import importlib
import multiprocessing
import multiprocessing.connection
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


def _init_worker(parent_pid: int, environ: dict) -> None:
    """Worker initializer: the sweep's environment (a fork server's child inherits the server's,
    which may be older), and the worker ends with the sweep's process."""
    os.environ.clear()
    os.environ.update(environ)
    _die_with_parent(parent_pid)


def _die_with_parent(parent_pid: int) -> None:
    """End this worker when the sweep's process ends, even by SIGKILL.

    A thread waits on the parent's sentinel (a pipe that reads EOF once the sweep's process is
    gone: spawned or forked by the fork server alike); without one it polls the parent's pid.
    When the sweep's process is the worker's parent (spawn), ``PR_SET_PDEATHSIG`` on Linux too.
    """
    if sys.platform.startswith("linux") and os.getppid() == parent_pid:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    parent = multiprocessing.parent_process()
    sentinel = parent.sentinel if parent is not None and parent.pid == parent_pid else None

    def watch():
        if sentinel is not None:
            multiprocessing.connection.wait([sentinel])  # ready at EOF: the parent is gone
        else:
            while pid_alive(parent_pid):
                time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="vlcsim-parent-watchdog").start()


def clean_stale_temp() -> None:
    """Remove temporary folders (``vlcsim-sweep-PID-*``) of sweeps whose process is gone."""
    for tmp in Path(tempfile.gettempdir()).glob(TEMP_PREFIX + "*-*"):
        pid = tmp.name[len(TEMP_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and not pid_alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True)


#: What point tasks import (not Mitsuba): the fork server imports it once for every worker.
WORKER_MODULES = ("cv2", "vlcsim.detect", "vlcsim.render", "vlcsim.sensor", "vlcsim.sweep.metrics",
                  "vlcsim.sweep.executors")


def _import_pipeline() -> str:
    """Import what point tasks need (not Mitsuba; :mod:`vlcsim.render` imports it lazily), so the
    first task does not pay for it; returns where vlcsim was imported from."""
    for name in WORKER_MODULES:
        importlib.import_module(name)
    import vlcsim

    return vlcsim.__file__


def pool_context(method: str | None = None):
    """The multiprocessing context of local workers: a fork server that imports
    :data:`WORKER_MODULES` once (each worker a fork of it: one import for all workers, and no
    Dr.Jit in it to inherit) where the platform has one, else ``spawn``."""
    if method is None:
        method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() \
            else "spawn"
    context = multiprocessing.get_context(method)
    if method == "forkserver":
        context.set_forkserver_preload(list(WORKER_MODULES))  # (once the server runs: no-op)
    return context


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
    """A pool of ``workers`` processes (default: one per core; :func:`pool_context`), started at
    once.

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
        self._tmp = tempfile.TemporaryDirectory(prefix=f"{TEMP_PREFIX}{os.getpid()}-")
        self._count = 0
        self._start(pool_context())

    def _start(self, context) -> None:
        """Start the workers and import the pipeline there, from a thread: a fork server's first
        worker is forked only once the server has imported the pipeline, and this process
        creates the store and renders meanwhile."""
        self._context = context
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=self.workers, mp_context=context, initializer=_init_worker,
            initargs=(os.getpid(), dict(os.environ)))
        self._started: list = []
        self._checked = False

        def start():
            for _ in range(self.workers):
                self._started.append(self._pool.submit(_import_pipeline))

        self._starter = threading.Thread(target=start, daemon=True, name="vlcsim-worker-start")
        self._starter.start()

    def _ready(self) -> concurrent.futures.ProcessPoolExecutor:
        """The pool, once its workers have started (the first task would wait for them anyway).
        Workers that imported vlcsim from elsewhere than this process (a fork server started
        with another ``sys.path``) are replaced by spawned ones."""
        if not self._checked:
            self._starter.join()
            self._checked = True
            import vlcsim

            found = set()
            for future in self._started:
                try:
                    found.add(future.result())
                except Exception:  # noqa: BLE001 - a broken pool fails the first task
                    pass
            if found - {vlcsim.__file__} and self._context.get_start_method() != "spawn":
                self._pool.shutdown(wait=True)
                self._start(multiprocessing.get_context("spawn"))
                return self._ready()
        return self._pool

    def submit(self, fn, *args):
        return self._ready().submit(fn, *args)

    def _next_path(self) -> str:
        self._count += 1
        return str(Path(self._tmp.name) / f"shared{self._count}.pickle")

    def render(self, fn, *args):
        """A render task: here (Mitsuba uses every core) or, with ``render_workers``, in a worker
        that writes the basis to a temporary file."""
        if self.renders_here:
            return _finished(fn, *args)
        return self._ready().submit(_render_to_file, self._next_path(), self.render_threads, fn, *args)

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
        self._starter.join()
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
