"""Choose the Mitsuba variant once, and never let Dr.Jit abort the interpreter.

Policy: the variant the user already set wins; else ``VLCSIM_VARIANT``; else ``cuda_ad_rgb`` when a
CUDA driver is present; else ``llvm_ad_rgb``, which needs libLLVM ≥ 16 (Debian's 14/15 make Dr.Jit
abort the process with "LLVM ERROR: Cannot select … fminimum"). The libLLVM is located *before*
Dr.Jit is imported and passed to it through ``DRJIT_LIBLLVM_PATH``.
"""

from __future__ import annotations

import ctypes.util
import functools
import glob
import os
import re
from pathlib import Path

MIN_LLVM_MAJOR = 16
LLVM_FIX = ("install libLLVM >= 16 (Debian/Ubuntu: 'apt-get install -y libllvm19') or set "
            "DRJIT_LIBLLVM_PATH to such a libLLVM.so")
_LIB_DIRS = ["/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib",
             "/usr/local/lib", "/opt/homebrew/opt/llvm/lib", "/usr/local/opt/llvm/lib"]


class VariantError(RuntimeError):
    """No usable Mitsuba variant; the message says how to fix it."""


def llvm_major(path) -> int | None:
    """Major version encoded in a libLLVM file name (``libLLVM-19.so``, ``libLLVM.so.19.1``)."""
    m = re.search(r"libLLVM(?:-(\d+)|\.so\.(\d+)|\.(\d+)\.dylib)", Path(path).name)
    return int(next(g for g in m.groups() if g)) if m else None


def find_libllvm() -> Path | None:
    """The newest libLLVM ≥ 16 on this machine, or None."""
    candidates = []
    for d in _LIB_DIRS + sorted(glob.glob("/usr/lib/llvm-*/lib")):
        for f in glob.glob(os.path.join(d, "libLLVM*")):
            major = llvm_major(f)
            if major is not None and major >= MIN_LLVM_MAJOR:
                candidates.append((major, f))
    return Path(max(candidates)[1]) if candidates else None


def _cuda_available() -> bool:
    if ctypes.util.find_library("cuda") is None:
        return False
    try:
        lib = ctypes.CDLL(ctypes.util.find_library("cuda"))
        count = ctypes.c_int(0)
        return lib.cuInit(0) == 0 and lib.cuDeviceGetCount(ctypes.byref(count)) == 0 \
            and count.value > 0
    except OSError:
        return False


def _prepare_llvm() -> None:
    given = os.environ.get("DRJIT_LIBLLVM_PATH")
    if given:
        major = llvm_major(given)
        if not Path(given).exists() or (major is not None and major < MIN_LLVM_MAJOR):
            raise VariantError(f"DRJIT_LIBLLVM_PATH={given!r} is missing or older than LLVM "
                               f"{MIN_LLVM_MAJOR}: {LLVM_FIX}")
        return
    lib = find_libllvm()
    if lib is None:
        raise VariantError(f"no libLLVM >= {MIN_LLVM_MAJOR} found for Mitsuba's LLVM variants: "
                           f"{LLVM_FIX}")
    os.environ["DRJIT_LIBLLVM_PATH"] = str(lib)


def choose_variant() -> str:
    """The variant name vlcsim will use (does not import Mitsuba)."""
    wanted = os.environ.get("VLCSIM_VARIANT")
    if wanted:
        return wanted
    return "cuda_ad_rgb" if _cuda_available() else "llvm_ad_rgb"


def mitsuba():
    """Import Mitsuba with the chosen variant set; return ``mi``.

    vlcsim's plugins are registered by :func:`vlcsim.plugins.register_plugins`, which
    :func:`vlcsim.scene.load_scene` calls (this module is infrastructure and imports no stage).
    """
    import sys

    if "mitsuba" in sys.modules and sys.modules["mitsuba"].variant() is not None:
        mi = sys.modules["mitsuba"]
    else:
        variant = choose_variant()
        if variant.startswith("llvm_"):
            _prepare_llvm()
        import mitsuba as mi

        jit = [v for v in mi.variants() if not v.startswith("scalar_")]
        if variant not in jit:
            raise VariantError(f"VLCSIM_VARIANT={variant!r}: expected one of " + ", ".join(jit)
                               + " (vlcsim's plugins need a JIT variant)")
        mi.set_variant(variant)
    return mi


@functools.cache
def drjit_backend():
    """The Dr.Jit backend module of the variant (``drjit.llvm`` or ``drjit.cuda``), without
    importing Mitsuba when it is not loaded yet (the sensor kernel needs Dr.Jit alone). Chosen
    once per process, like the variant."""
    import sys

    mi = sys.modules.get("mitsuba")
    variant = mi.variant() if mi is not None and mi.variant() is not None else choose_variant()
    if variant.startswith("llvm_") and "drjit" not in sys.modules:
        _prepare_llvm()
    import drjit as dr

    return dr.cuda if variant.startswith("cuda_") else dr.llvm
