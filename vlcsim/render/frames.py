"""Rendered frames and basis images, and composing a frame from a basis (host side, NumPy)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vlcsim.errors import ParameterError
from vlcsim.io import write_exr

RADIANCE_UNIT = "W sr^-1 m^-2 per RGB channel"


@dataclass(frozen=True)
class Frame:
    """One rendered frame: float32 linear radiance (H, W, C), row windows (H, 2) s, metadata."""

    radiance: np.ndarray
    row_windows_s: np.ndarray
    metadata: dict

    def write_exr(self, path) -> Path:
        """Write the radiance as float32 OpenEXR with the metadata in a header attribute."""
        return write_exr(path, self.radiance, self.metadata)


@dataclass(frozen=True)
class Basis:
    """Per-LED and ambient images of a static camera (float32 (H, W, C) each)."""

    leds: dict
    ambient: np.ndarray
    metadata: dict


@dataclass(frozen=True)
class Composition:
    """A frame not yet composed: ``ambient_scale·ambient + Σ_k M_k(r)·B_k`` of ``basis``.

    The sensor's Dr.Jit engine composes it inside its kernel (the basis stays on the device and
    no radiance array is made); :meth:`radiance` composes it on the host.
    """

    basis: Basis
    means: dict
    ambient_scale: float = 1.0

    def radiance(self) -> np.ndarray:
        """The composed float32 (H, W, C) radiance (:func:`compose`)."""
        out = compose(self.basis, self.means)
        if self.ambient_scale != 1.0:
            out += np.float32(self.ambient_scale - 1.0) * self.basis.ambient
        return out

    def weights(self) -> np.ndarray:
        """``(H, K)`` float32 per-row LED weights, in the basis's LED order (checked)."""
        ids = list(self.basis.leds)
        missing = set(self.means) ^ set(ids)
        if missing:
            raise ParameterError("means", sorted(missing), "one entry per basis LED: "
                                 + ", ".join(ids))
        h = self.basis.ambient.shape[0]
        w = np.stack([np.broadcast_to(np.asarray(self.means[k], np.float32), (h,))
                      for k in ids], axis=1) if ids else np.zeros((h, 0), np.float32)
        return np.ascontiguousarray(w)


def compose(basis: Basis, means: dict) -> np.ndarray:
    """Frame from basis images and per-row LED means: ``ambient + Σ_k M_k(r)·B_k`` (float32).

    One batched matrix product over rows (float32 accumulation; its relative error, ~1e-7, is far
    below the Monte Carlo noise of the basis images).
    """
    ids = list(basis.leds)
    missing = set(means) ^ set(ids)
    if missing:
        raise ParameterError("means", sorted(missing), "one entry per basis LED: " + ", ".join(ids))
    stack = basis_stack(basis)
    rows = stack.shape[0]
    weights = np.stack([np.asarray(means[k], np.float32) for k in ids], axis=1)  # (H, K)
    out = np.matmul(weights[:, None, :], stack).reshape(rows, *basis.ambient.shape[1:])
    out += basis.ambient
    return out


def basis_stack(basis: Basis) -> np.ndarray:
    """``(H, K, W·C)`` float32 array of the LED images, laid out for :func:`compose` (cached)."""
    cached = basis.metadata.get("_stack")
    if cached is None:
        h = basis.ambient.shape[0]
        cached = np.ascontiguousarray(
            np.stack([basis.leds[k].reshape(h, -1) for k in basis.leds], axis=1), np.float32)
        basis.metadata["_stack"] = cached
    return cached
