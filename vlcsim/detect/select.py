"""Choosing among detections: the strongest one of each LED id.

A split blob or a reflection can give one LED several detections; a consumer that needs each LED
once (PnP, the twin, the sweep's position error) keeps the strongest of them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TypeVar

D = TypeVar("D")

__all__ = ["strongest_per_id"]


def _snr_db(detection) -> float:
    return detection.snr_db


def strongest_per_id(detections: Iterable[D], key: Callable[[D], float] = _snr_db) -> dict:
    """The strongest detection of each ``led_id``.

    Parameters
    ----------
    detections : iterable of Detection
        Any objects with a ``led_id`` (filter them beforehand, e.g. by an SNR threshold).
    key : callable, optional
        Strength of a detection, larger is stronger; by default its SNR (Eq. 3.6, dB,
        ``snr_db``). ``lambda d: -d.p_value`` ranks ``cfar`` detections by p-value.

    Returns
    -------
    dict
        ``led_id`` → detection, ids in order of first appearance; of equally strong detections of
        one id the first is kept.
    """
    best: dict = {}
    for d in detections:
        if d.led_id not in best or key(d) > key(best[d.led_id]):
            best[d.led_id] = d
    return best
