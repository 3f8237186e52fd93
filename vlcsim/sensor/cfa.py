"""Colour-filter array: one colour per pixel through a Bayer pattern, and OpenCV demosaicing.

A pattern names the 2×2 block at the image's top-left corner, row by row: ``"RGGB"`` has red at
(row 0, column 0) and blue at (1, 1). OpenCV's classic codes name the block at the *second* row
and column instead (``COLOR_BayerBG2RGB`` demosaics an RGGB sensor); its ``COLOR_Bayer<RGGB>2RGB``
aliases follow the top-left convention used here, so they are the ones used.
"""

from __future__ import annotations

import numpy as np

#: Image channel (R, G, B = 0, 1, 2) of each colour-filter letter.
CFA_CHANNEL = {"R": 0, "G": 1, "B": 2}


def mosaic(rgb: np.ndarray, qe: np.ndarray, pattern: str, *, out: np.ndarray) -> None:
    """``out = rgb[..., channel]·qe[channel]`` through ``pattern`` (``rgb`` starts on an even row)."""
    for i, name in enumerate(pattern):
        dy, dx, c = i // 2, i % 2, CFA_CHANNEL[name]
        np.multiply(rgb[dy::2, dx::2, c], qe[c], out=out[dy::2, dx::2])


def demosaic(raw: np.ndarray, pattern: str) -> np.ndarray:
    """H×W×3 RGB from an H×W integer mosaic of ``pattern`` (OpenCV's bilinear demosaic)."""
    import cv2

    codes = {"RGGB": cv2.COLOR_BayerRGGB2RGB, "BGGR": cv2.COLOR_BayerBGGR2RGB,
             "GRBG": cv2.COLOR_BayerGRBG2RGB, "GBRG": cv2.COLOR_BayerGBRG2RGB}
    return cv2.cvtColor(raw, codes[pattern])
