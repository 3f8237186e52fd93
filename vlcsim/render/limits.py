"""Bounds checked before any rendering work: memory of a frame, and the frame start time.

Memory is estimated from the image size, the samples of one launch and the strategy's number of
images held at once, and compared with the memory available now (``MemAvailable``), so an
impossible ``--width 100000`` is a one-line error instead of an allocation failure minutes later.

Times: the host computes each row's exposure window ``t_frame + r·τ_row`` in float64. Its spacing
at ``t_frame`` is ``|t_frame|·2⁻⁵²``; keeping it below ``2⁻²⁴·τ_row`` — the float32 precision with
which Mitsuba carries frame-relative ray times — bounds ``|t_frame| ≤ 2²⁸·τ_row`` (2.3 h at
τ_row = 31 µs). Far beyond it (``t0_s = 1e300``) every row's window collapses onto one value.
"""

from __future__ import annotations

import os

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError
from vlcsim.render.launch import SAMPLES_PER_BLOCK, VALUES_PER_BLOCK

BYTES_PER_PIXEL = 96  # film block (5 float32), developed image, NumPy copies and concatenation
BYTES_PER_IMAGE_PIXEL = 12  # one more float32 RGB image held (basis images and their stack)
BYTES_PER_SAMPLE = 64  # wavefront state of one sample in a launch (sampler, ray, throughput)
BYTES_PER_FILM_VALUE = 12  # a light-group launch's film value: image block, developed, NumPy copy
T_FRAME_MAX_ROWS = 2**28  # |frame start| ≤ 2^28·τ_row (see the module docstring)
#: The one bound on samples per pixel, checked by :func:`vlcsim.render.render` and by every
#: command and config that takes an spp (sweeps, datasets, populations, videos). It is what the
#: render path accepts; memory is bounded separately (:func:`check_memory`, a launch is at most
#: ``max(2²⁴, W·spp)`` samples). The 4096 that configs and ``position`` once used was only a
#: convenience, not a limit of the renderer.
MAX_SPP = 1 << 16


def available_bytes() -> int:
    """Memory available to a new allocation now (``MemAvailable``; physical memory elsewhere)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def render_bytes(camera: CameraPreset, spp: int, images: int = 1, *, windows=None,
                 pasted: bool = False) -> int:
    """Estimated peak memory (bytes) of rendering ``camera``'s frame at ``spp``.

    ``images`` counts the images held at once (``2K + 2`` for a K-LED basis; a basis adds the
    film of one light-group launch, ``3·(K + 2) + 1`` values a pixel, at most
    :data:`~vlcsim.render.launch.VALUES_PER_BLOCK`, times 12 bytes). ``windows``
    (:class:`~vlcsim.render.launch.Window` list, rendered one after another) replaces the full frame
    by the largest window; ``pasted`` adds the full-size float32 frame they are pasted into
    (``12·H·W``: 403 MB for a 7712×4352 sensor). A launch covers whole rows, so its wavefront is
    at least one row: ``max(min(h·w·spp, 2²⁴), w·spp)``.
    """
    sizes = [(camera.width, camera.height)] if not windows else \
        [(win.width, win.height) for win in windows]
    width, height = max(sizes, key=lambda s: s[0] * s[1])
    pixels = width * height
    wavefront = max(min(pixels * spp, SAMPLES_PER_BLOCK), max(w for w, _ in sizes) * spp)
    frame = camera.width * camera.height * BYTES_PER_IMAGE_PIXEL if pasted else 0
    groups = images // 2  # K + 1 for a basis
    film = 0 if images <= 1 else BYTES_PER_FILM_VALUE * min(
        pixels * (3 * (groups + 1) + 1), max(VALUES_PER_BLOCK, max(w for w, _ in sizes)
                                             * (3 * (groups + 1) + 1)))
    return (pixels * (BYTES_PER_PIXEL + images * BYTES_PER_IMAGE_PIXEL)
            + wavefront * BYTES_PER_SAMPLE + frame + film)


def check_memory(camera: CameraPreset, spp: int, images: int = 1, *, windows=None,
                 pasted: bool = False) -> None:
    """Refuse a render whose estimated memory exceeds what is available now."""
    need, have = render_bytes(camera, spp, images, windows=windows, pasted=pasted), \
        available_bytes()
    if need > have:
        what = f"{camera.width}x{camera.height}" if not windows else \
            f"{len(windows)} window(s) of a {camera.width}x{camera.height} frame"
        raise ParameterError("roi" if windows else "width", camera.width if not windows else
                             [w.to_list() for w in windows],
                             f"an image whose render fits in memory ({what} at {spp} spp needs "
                             f"about {need / 2**30:.3g} GiB, {have / 2**30:.3g} GiB available)")


def check_frame_start(t_frame_s: float, row_time_s: float, *, name: str = "t0_s") -> float:
    """Refuse a frame start ``|t| > 2²⁸·τ_row`` (s), where row windows lose float32 precision."""
    bound = T_FRAME_MAX_ROWS * row_time_s
    if not abs(t_frame_s) <= bound:
        raise ParameterError(name, t_frame_s,
                             f"a frame start t0_s + frame_index·frame_period_s in [-{bound:g}, "
                             f"{bound:g}] s (2^28·row_time_s: beyond it float64 row windows are "
                             "coarser than float32 precision of row_time_s)")
    return t_frame_s
