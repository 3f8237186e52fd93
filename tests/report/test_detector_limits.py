"""The detector-limits entry's bounds and tallies (vlcsim.report.detector_limits)."""

import math

import numpy as np
import pytest

from vlcsim.report.detector_limits import (
    RECALL_PERIODS,
    RECALL_SNR_DB,
    curves,
    frequency_crb_relative,
    headline,
    ideal_detection_probability,
)


@pytest.mark.parametrize("snr_db", [8.0, 11.0, 14.0])
def test_ideal_detection_probability_is_the_known_noise_test_by_monte_carlo(snr_db):
    # The ideal test: |X|²/E|noise|² against ln(C/α) for a tone whose Eq. 3.6 SNR (signal plus
    # noise over noise) is snr_db. 20 000 draws of complex Gaussian noise plus the tone.
    rng = np.random.default_rng(4)
    candidates, alpha, draws = 5, 1e-3, 20_000
    amplitude = math.sqrt(10 ** (snr_db / 10) - 1)   # |signal|² / E|noise|²
    noise = (rng.normal(size=draws) + 1j * rng.normal(size=draws)) / math.sqrt(2)
    stat = np.abs(amplitude + noise) ** 2
    measured = np.mean(stat > math.log(candidates / alpha))
    expected = ideal_detection_probability(snr_db, candidates=candidates, false_alarm=alpha)
    assert measured == pytest.approx(float(expected), abs=4 * math.sqrt(0.25 / draws))
    # Noise alone crosses the threshold at α/C.
    assert np.mean(np.abs(noise) ** 2 > math.log(candidates / alpha)) == pytest.approx(
        alpha / candidates, abs=4 * math.sqrt(alpha / candidates / draws))


def test_frequency_crb_relative_is_kays_bound_in_periods_and_eq_3_6_snr():
    # 1/(π·P·√SNR) against var(ν̂) = 12/((2π)²·η·N(N²−1)) with η = 3·SNR/N, N ≫ 1.
    rng = np.random.default_rng(0)
    for _ in range(20):
        n, nu, snr_db = int(rng.integers(200, 2000)), rng.uniform(0.01, 0.4), rng.uniform(5, 40)
        snr = 10 ** (snr_db / 10)
        kay = math.sqrt(12 / ((2 * math.pi) ** 2 * (3 * snr / n) * n * (n * n - 1))) / nu
        assert frequency_crb_relative(nu * n, snr_db) == pytest.approx(kay, rel=1e-5)


def _measured():
    tags = []
    for i in range(40):
        strong = i < 20
        tags.append({"rows": 30 + i, "periods": 3.0 + i / 10 if strong else 1.0,
                     "snr_db": 20.0 if strong else 5.0, "distance_m": 5.0, "candidates": 4,
                     "true_frequency_hz": 2000.0,
                     "found_cfar": strong and i != 0, "found_snr": strong and i % 2 == 0,
                     "frequency_error_cfar": 0.001 if strong and i != 0 else None,
                     "frequency_error_snr": 0.01 if strong and i % 2 == 0 else None})
    frames = [{"foreign_count": k % 5, "candidates": 4, "false_ids_cfar": 0,
               "false_ids_snr": int(k % 5 == 4)} for k in range(25)]
    for f in frames:
        for rule in ("cfar", "snr"):
            for kind in ("foreign", "wrong_tag", "near_tag", "surface"):
                f[f"false_ids_{rule}_{kind}"] = f[f"false_ids_{rule}"] if kind == "surface" else 0
        f["false_ids_snr_surface"], f["false_ids_snr_foreign"] = 0, f["false_ids_snr"]
    return {"tags": tags, "frames": frames, "false_alarm": 1e-3, "rules": ["cfar", "snr"]}


def test_headline_and_curves_count_what_they_say():
    m = _measured()
    head = headline(m)
    assert head["strong_tags"] == 20 and RECALL_PERIODS <= 3.0 and RECALL_SNR_DB <= 20.0
    assert head["cfar"]["recall_strong"]["value"] == pytest.approx(19 / 20)
    assert head["snr"]["recall_strong"]["value"] == pytest.approx(10 / 20)
    assert head["cfar"]["frequency_error"]["median"] == pytest.approx(0.001)
    assert head["cfar"]["frequency_error"]["share_within_0.5%"] == 1.0
    assert head["snr"]["frequency_error"]["share_within_0.5%"] == 0.0
    assert head["cfar"]["false_ids"] == 0 and head["snr"]["false_ids"] == 5
    assert head["snr"]["misidentifications"] == 5 and head["snr"]["false_ids_by_kind"]["foreign"] == 5
    lo, hi = head["cfar"]["frames_with_false_id"]["low"], head["cfar"]["frames_with_false_id"]["high"]
    assert lo == 0.0 and 0.1 < hi < 0.15   # Wilson 95% of 0/25
    curve = curves(m)
    by_period = curve["detection_vs_periods"]
    assert sum(e["tags"] for e in by_period) == 40
    weak = next(e for e in by_period if e["low"] == 1.0)
    assert weak["tags"] == 20 and weak["cfar"]["value"] == 0.0
    assert weak["ideal"] == pytest.approx(float(ideal_detection_probability(
        5.0, candidates=4, false_alarm=1e-3)))
    foreign = {e["foreign_objects"]: e for e in curve["false_ids_vs_foreign_objects"]}
    assert foreign["3+"]["frames"] == 10 and foreign["3+"]["snr"]["value"] == pytest.approx(0.5)
    assert foreign["0"]["cfar"]["value"] == 0.0
    assert foreign["3+"]["snr_misidentified"]["value"] == pytest.approx(0.5)


def test_false_id_kinds_follow_the_labels():
    from vlcsim.report.detector_limits import false_id_kind

    labels = {"leds": [
        {"role": "tag", "led_id": "T0", "channel": "C0", "centroid_px": [50.0, 50.0], "area_px": 100},
        {"role": "foreign", "led_id": "F0", "centroid_px": [150.0, 50.0], "area_px": 100}],
        "foreign_objects": [{"in_view": True, "bbox_px": [0, 150, 40, 190]}]}
    def kind(x, y, led):
        return false_id_kind(labels, {"led_id": led, "centroid_px": [x, y]})
    assert kind(51.0, 50.0, "C1") == "wrong_tag"       # on the tag, another channel's id
    assert kind(60.0, 50.0, "C0") == "near_tag"        # 10 px: within 4 radii (r = 2.8 → 3 px)
    assert kind(150.0, 51.0, "C0") == "foreign"        # on a foreign light
    assert kind(20.0, 170.0, "C0") == "foreign"        # inside a sign's box
    assert kind(100.0, 120.0, "C0") == "surface"       # nowhere: the tag's light on a surface
