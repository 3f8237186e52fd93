"""Output encoding of the ADC's DN, and its inverse.

``x = (DN − black)/(white − black)`` clipped to [0, 1], then ``"gamma"`` ``V = V_max·x^(1/γ)``
(thesis Eq. 2.1, γ = 2.2), ``"srgb"`` the sRGB OETF (colour-science), ``"linear"``
``V = V_max·x``, or ``"raw"`` (the DN themselves); ``V_max = 2**bit_depth_out − 1``. Integer DN
are encoded through a lookup table built with the same functions.
"""

from __future__ import annotations

import functools

import numpy as np

from vlcsim.errors import check_choice

#: Output encodings of :func:`vlcsim.sensor.apply_sensor`.
OUTPUTS = ("gamma", "srgb", "linear", "raw")


def encode(raw_dn: np.ndarray, *, output: str, black: float, white: int, bits: int,
           gamma: float) -> np.ndarray:
    """Encode DN to code values (uint8/uint16; uint16 DN for ``"raw"``)."""
    if output == "raw":
        return raw_dn if raw_dn.dtype == np.uint16 else np.round(raw_dn).astype(np.uint16)
    if raw_dn.dtype == np.uint16:
        return lut(output, black, white, bits, gamma)[raw_dn]
    encoded = encode_linear(_normalize(raw_dn, black, white), output=output, gamma=gamma)
    return np.round((2 ** bits - 1) * encoded).astype(np.uint8 if bits == 8 else np.uint16)


@functools.lru_cache(maxsize=16)
def lut(output: str, black: float, white: int, bits: int, gamma: float) -> np.ndarray:
    """Read-only lookup table DN (0…white) → code value of :func:`encode`."""
    x = _normalize(np.arange(white + 1, dtype=np.float64), black, white)
    table = np.round((2 ** bits - 1) * encode_linear(x, output=output, gamma=gamma))
    table = table.astype(np.uint8 if bits == 8 else np.uint16)
    table.setflags(write=False)
    return table


def _normalize(dn: np.ndarray, black: float, white: int) -> np.ndarray:
    return np.clip((dn - black) / (white - black), 0.0, 1.0)


def encode_linear(x, *, output: str = "gamma", gamma: float = 2.2) -> np.ndarray:
    """Encode linear values in [0, 1]: ``x**(1/γ)`` (Eq. 2.1), the sRGB OETF or identity."""
    check_choice("output", output, ("gamma", "srgb", "linear"))
    x = np.asarray(x, dtype=np.float64)
    if output == "gamma":
        return x ** (1.0 / gamma)
    if output == "srgb":
        import colour

        return colour.cctf_encoding(x, function="sRGB")
    return x


def decode_image(image, *, output: str = "gamma", gamma: float = 2.2) -> np.ndarray:
    """Inverse of the encoding: linear values in [0, 1] from uint8/uint16 code values."""
    check_choice("output", output, ("gamma", "srgb", "linear"))
    image = np.asarray(image)
    v = image.astype(np.float64) / np.iinfo(image.dtype).max
    if output == "gamma":
        return v ** gamma
    if output == "srgb":
        import colour

        return colour.cctf_decoding(v, function="sRGB")
    return v
