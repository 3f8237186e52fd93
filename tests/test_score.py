"""The scoring protocol (``vlcsim.score``): the matching rule, the metrics and their intervals
against closed forms, the strata, one-line errors, and ``vlcsim score`` / ``vlcsim detect
--dataset`` on tiny hand-built ``vlcsim-population`` datasets."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from vlcsim import score as sc
from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.errors import ParameterError
from vlcsim.io import write_png

CAM = get_preset("generic640").scaled(160)
AREA_SMALL = 80.0      # ρ = 5.0 px: radius max(3, 2.5) = 3 px
AREA_LARGE = 2000.0    # ρ = 25.2 px: radius 12.6 px


def tag(led_id, x, y, *, frequency_hz=1000.0, area_px=AREA_SMALL, visible=True, **strata):
    base = {"distance_m": 3.0, "rows": 10, "pixels": area_px, "periods": 1.5,
            "predicted_snr_db": 20.0, "incidence_deg": 20.0}
    return {"led_id": led_id, "role": "tag", "kind": "square", "frequency_hz": frequency_hz,
            "channel_hz": [frequency_hz - 200.0, frequency_hz + 200.0],
            "centroid_px": [float(x), float(y)] if visible else None,
            "mask_centroid_px": [float(x), float(y)] if visible else None,
            "bbox_px": [int(x) - 5, int(y) - 5, int(x) + 5, int(y) + 5] if visible else None,
            "area_px": area_px if visible else 0, "visible": visible, "strata": {**base, **strata}}


def foreign(led_id, x, y):
    return {"led_id": led_id, "role": "foreign", "kind": "fluorescent", "frequency_hz": None,
            "channel_hz": None, "centroid_px": [float(x), float(y)], "mask_centroid_px": None,
            "bbox_px": None, "area_px": 50, "visible": True, "strata": {}}


def labels(i, leds, *, camera=CAM, camera_name="generic640", jpeg_quality=None, foreign_in_view=(),
           candidates_hz=None, foreign_count=None):
    ext = "png" if jpeg_quality is None else "jpg"
    plan = candidates_hz or {t["led_id"]: t["frequency_hz"] for t in leds if t["role"] == "tag"}
    return {"format": "vlcsim-population-labels", "version": 1, "id": f"{i:06d}",
            "room": "room0000", "image": f"images/{i:06d}.{ext}", "mask": f"masks/{i:06d}.png",
            "width": camera.width, "height": camera.height, "camera": camera.to_dict(),
            "camera_name": camera_name, "readout_axis": 0, "exposure_s": 1e-4, "iso": 200.0,
            "jpeg_quality": jpeg_quality, "candidates_hz": plan,
            "foreign_in_view": list(foreign_in_view),
            "foreign_count": len(foreign_in_view) if foreign_count is None else foreign_count,
            "leds": leds}


def write_population(root, frames, images=None, splits=None):
    """A vlcsim-population dataset in ``root`` with these labels (and images, else blank PNGs)."""
    import hashlib

    entries = []
    for k, lab in enumerate(frames):
        path = root / "labels" / f"{lab['id']}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(lab))
        img = images[k] if images is not None else np.zeros((lab["height"], lab["width"]), np.uint8)
        if lab["image"].endswith(".png"):
            write_png(root / lab["image"], img)
        else:  # a JPEG frame, as the population writes with jpeg_quality
            import cv2

            (root / lab["image"]).parent.mkdir(parents=True, exist_ok=True)
            assert cv2.imwrite(str(root / lab["image"]), img)
        entries.append({"id": lab["id"], "room": lab["room"],
                        "split": splits[k] if splits else "test",
                        "labels": f"labels/{lab['id']}.json",
                        "labels_sha256": hashlib.sha256(path.read_bytes()).hexdigest()})
    (root / "manifest.json").write_text(json.dumps(
        {"format": "vlcsim-population", "version": 1, "name": "t", "images": entries}))
    return root


def perfect(frames):
    return {"detector": "oracle", "images": [
        {"image": lab["image"], "detections": [
            {"led_id": t["led_id"], "centroid_px": list(t["centroid_px"])}
            for t in sc.target_tags(lab)]} for lab in frames]}


@pytest.fixture
def frames():
    """Three images, 6 visible targets, an invisible tag and a foreign light."""
    return [labels(0, [tag("T0", 30, 40), tag("T1", 100, 60, frequency_hz=2500.0,
                                                    area_px=AREA_LARGE, distance_m=9.0)],
                   jpeg_quality=90),
            labels(1, [tag("T0", 50, 50, distance_m=1.0), tag("T1", 0, 0, visible=False),
                       foreign("F0", 120, 90)], foreign_in_view=["fluorescent"]),
            labels(2, [tag("T0", 20, 20), tag("T1", 80, 80, frequency_hz=2500.0, distance_m=20.0),
                       tag("T2", 140, 100, frequency_hz=4000.0)], camera_name="other")]


@pytest.fixture
def dataset(tmp_path, frames):
    return write_population(tmp_path / "ds", frames)


def test_perfect_predictions(dataset, frames):
    s = sc.score(dataset, perfect(frames))
    assert (s["images"], s["tags"], s["predictions"], s["true_positives"], s["false_ids"]) == \
        (3, 6, 6, 6, 0)
    assert s["recall"]["value"] == 1 and s["precision"]["value"] == 1
    assert s["false_ids_per_frame"]["value"] == 0 and s["id_accuracy"]["value"] == 1
    assert s["centroid_error_px"]["median"] == 0 and s["centroid_error_px"]["n"] == 6
    assert s["recall"]["high"] == 1 and s["recall"]["n"] == 6
    assert s["images_without_predictions"] == 0 and s["detector"] == "oracle"
    assert s["format"] == "vlcsim-score" and s["version"] == 1
    json.dumps(s, allow_nan=False)  # strict JSON: infinite bin edges are null


@pytest.mark.parametrize("beyond", [True, False])
def test_the_match_radius_is_max_of_3_px_and_half_the_led_radius(dataset, frames, beyond):
    """Every prediction moved by r_t + 1 px misses (recall 0, all false ids); by r_t − 0.5 px
    it still matches, with that distance as its error."""
    preds = perfect(frames)
    radii = {}
    for lab, entry in zip(frames, preds["images"], strict=True):
        for t, d in zip(sc.target_tags(lab), entry["detections"], strict=True):
            r = max(3.0, 0.5 * math.sqrt(t["area_px"] / math.pi))
            assert sc.match_radius_px(t) == pytest.approx(r)
            radii[r] = True
            shift = r + 1.0 if beyond else r - 0.5
            d["centroid_px"] = [t["centroid_px"][0] + shift * 0.6, t["centroid_px"][1] - shift * 0.8]
    assert sorted(radii) == [3.0, pytest.approx(0.5 * math.sqrt(AREA_LARGE / math.pi))]
    s = sc.score(dataset, preds)
    if beyond:
        assert s["recall"]["value"] == 0 and s["false_ids"] == 6
        assert s["id_accuracy"]["n"] == 0 and s["id_accuracy"]["value"] is None
        assert s["centroid_error_px"]["median"] is None
    else:
        assert s["recall"]["value"] == 1 and s["false_ids"] == 0
        assert s["centroid_error_px"]["median"] == pytest.approx(2.5)


def test_an_invented_id_is_one_false_id(dataset, frames):
    preds = perfect(frames)
    preds["images"][1]["detections"].append({"led_id": "T7", "centroid_px": [50.0, 50.0]})
    s = sc.score(dataset, preds)
    assert s["false_ids"] == 1 and s["true_positives"] == 6
    assert s["false_ids_per_frame"]["value"] == pytest.approx(1 / 3)
    assert s["precision"]["value"] == pytest.approx(6 / 7) and s["recall"]["value"] == 1


def test_predictions_on_foreign_or_invisible_lights_are_false_ids(dataset, frames):
    preds = perfect(frames)
    preds["images"][1]["detections"] += [{"led_id": "F0", "centroid_px": [120.0, 90.0]},
                                         {"led_id": "T1", "centroid_px": [0.0, 0.0]}]
    s = sc.score(dataset, preds)
    assert s["false_ids"] == 2 and s["recall"]["value"] == 1


def test_a_duplicate_prediction_is_a_false_id(dataset, frames):
    preds = perfect(frames)
    preds["images"][0]["detections"].append({"led_id": "T0", "centroid_px": [31.0, 40.0]})
    s = sc.score(dataset, preds)
    assert s["true_positives"] == 6 and s["false_ids"] == 1
    assert s["centroid_error_px"]["median"] == 0  # the nearer of the two is the match


@pytest.mark.parametrize(("frequency_hz", "match"), [(1000.0, True), (1199.0, True), (800.0, True),
                                                     (1201.0, False), (2500.0, False)])
def test_frequency_only_predictions_match_within_the_channel(tmp_path, frequency_hz, match):
    frames = [labels(0, [tag("T0", 40, 40)])]  # channel [800, 1200] Hz
    ds = write_population(tmp_path / "ds", frames)
    s = sc.score(ds, {"images": [{"image": "images/000000.png", "detections": [
        {"frequency_hz": frequency_hz, "centroid_px": [40.5, 40.0]}]}]})
    assert s["true_positives"] == int(match) and s["false_ids"] == int(not match)
    # the position-only match exists either way; its id is right only inside the channel
    assert s["id_accuracy"]["n"] == 1 and s["id_accuracy"]["value"] == float(match)


def test_led_id_decides_over_frequency(tmp_path):
    ds = write_population(tmp_path / "ds", [labels(0, [tag("T0", 40, 40)])])
    wrong_id = {"led_id": "T1", "frequency_hz": 1000.0, "centroid_px": [40.0, 40.0]}
    right_id = {"led_id": "T0", "frequency_hz": 9000.0, "centroid_px": [40.0, 40.0]}
    for det, tp in ((wrong_id, 0), (right_id, 1)):
        s = sc.score(ds, {"images": [{"image": "images/000000.png", "detections": [det]}]})
        assert s["true_positives"] == tp


def test_a_tag_sharing_a_channel_is_named_by_its_channel(tmp_path):
    """Two tags on channel C0 (frequency reuse): a detector told the plan reports C0 for both;
    each such prediction names the tag under it, and C1 names neither."""
    tags = [tag("T0", 40, 40) | {"channel": "C0"}, tag("T5", 100, 40) | {"channel": "C0"}]
    ds = write_population(tmp_path / "ds", [labels(0, tags, candidates_hz={"C0": 1000.0})])
    for name, tp in (("C0", 2), ("C1", 0)):
        s = sc.score(ds, {"images": [{"image": "images/000000.png", "detections": [
            {"led_id": name, "centroid_px": [40.0, 40.0]},
            {"led_id": name, "centroid_px": [100.0, 40.0]}]}]})
        assert s["true_positives"] == tp and s["false_ids"] == 2 - tp


def test_assignment_takes_the_most_matches_not_the_nearest_first(tmp_path):
    """Tags at x = 40 and 44 (radius 3 px), predictions at 42.5 (near both, nearer the second)
    and 46.5 (near the second only): one to one, both are matched by position, each right."""
    ds = write_population(tmp_path / "ds", [labels(0, [tag("T0", 40, 40), tag("T1", 44, 40)])])
    s = sc.score(ds, {"images": [{"image": "images/000000.png", "detections": [
        {"led_id": "T0", "centroid_px": [42.5, 40.0]},
        {"led_id": "T1", "centroid_px": [46.5, 40.0]}]}]})
    assert s["true_positives"] == 2
    assert s["id_accuracy"]["n"] == 2 and s["id_accuracy"]["value"] == 1


def test_position_matches_with_the_wrong_id_lower_id_accuracy(dataset, frames):
    preds = perfect(frames)
    preds["images"][0]["detections"][0]["led_id"] = "T2"  # right place, wrong id
    s = sc.score(dataset, preds)
    assert s["true_positives"] == 5 and s["false_ids"] == 1
    assert s["id_accuracy"]["n"] == 6 and s["id_accuracy"]["value"] == pytest.approx(5 / 6)


def test_wilson_interval_against_the_closed_form():
    # 8 of 10, z = 1.959964: (p + z²/2n ± z·sqrt(p(1−p)/n + z²/4n²)) / (1 + z²/n)
    w = sc.wilson(8, 10)
    assert w["value"] == 0.8 and w["n"] == 10
    assert w["low"] == pytest.approx(0.490162, abs=2e-6)
    assert w["high"] == pytest.approx(0.943318, abs=2e-6)
    assert sc.wilson(0, 10)["low"] == 0 and sc.wilson(10, 10)["high"] == 1
    # k = 0: the upper bound is z²/(n + z²)
    z2 = 1.959964 ** 2
    assert sc.wilson(0, 10)["high"] == pytest.approx(z2 / (10 + z2), abs=1e-6)
    assert sc.wilson(0, 0) == {"value": None, "low": None, "high": None, "n": 0}


def test_recall_of_8_of_10_tags_carries_the_wilson_interval(tmp_path):
    frames = [labels(i, [tag("T0", 40, 40), tag("T1", 100, 80, frequency_hz=2500.0)])
              for i in range(5)]
    ds = write_population(tmp_path / "ds", frames)
    preds = perfect(frames)
    for entry in preds["images"][:2]:
        entry["detections"].pop()
    s = sc.score(ds, preds)
    assert s["recall"] == sc.wilson(8, 10) and s["precision"]["value"] == 1


def test_garwood_interval():
    from scipy.stats import poisson

    g = sc.garwood(0, 4)
    assert g["value"] == 0 and g["low"] == 0 and g["n"] == 4
    assert g["high"] == pytest.approx(-math.log(0.025) / 4, rel=1e-9)  # 3.689 / frames
    assert g["high"] * 4 == pytest.approx(3.6889, abs=1e-4)
    # the exact interval: P(X ≤ k | μ_high) = P(X ≥ k | μ_low) = 2.5%
    for k in (1, 5, 40):
        g = sc.garwood(k, 10)
        assert g["value"] == k / 10
        assert poisson.cdf(k, 10 * g["high"]) == pytest.approx(0.025, rel=1e-6)
        assert poisson.sf(k - 1, 10 * g["low"]) == pytest.approx(0.025, rel=1e-6)
    assert sc.garwood(3, 0)["value"] is None


def test_no_false_ids_carry_the_garwood_bound(dataset, frames):
    s = sc.score(dataset, perfect(frames))
    assert s["false_ids_per_frame"]["high"] == pytest.approx(-math.log(0.025) / 3)


def test_centroid_error_median_bootstrap_is_seeded_and_brackets_the_median():
    e = np.random.default_rng(5).exponential(1.0, 200)
    a, b = sc.error_summary(e), sc.error_summary(list(e))
    assert a == b and a["n"] == 200
    assert a["median"] == pytest.approx(np.median(e)) and a["p90"] == pytest.approx(np.percentile(e, 90))
    assert a["median_low"] < a["median"] < a["median_high"]
    # the bootstrap's own spread: the median's standard error ≈ 1/(2 f(m) sqrt(n)) = 1/sqrt(n)
    assert a["median_high"] - a["median_low"] == pytest.approx(2 * 1.96 / math.sqrt(200), rel=0.35)


def test_numeric_strata_partition_the_tags(dataset, frames):
    s = sc.score(dataset, perfect(frames))
    for name, edges in sc.NUMERIC_STRATA.items():
        bins = s["strata"][name]
        assert len(bins) == len(edges) - 1
        assert sum(b["n"] for b in bins) == s["tags"] == 6
        assert all(b["precision"] is None and b["false_ids_per_frame"] is None for b in bins)
    d = {b["bin"]: b for b in s["strata"]["distance_m"]}
    assert list(d) == ["[0, 2)", "[2, 4)", "[4, 8)", "[8, 16)", "[16, inf)"]
    assert [d[k]["n"] for k in d] == [1, 3, 0, 1, 1]
    assert [d[k]["images"] for k in d] == [1, 2, 0, 1, 1]
    assert d["[16, inf)"]["low"] == 16 and d["[16, inf)"]["high"] is None
    assert d["[4, 8)"]["recall"]["value"] is None and d["[2, 4)"]["recall"]["value"] == 1
    assert s["strata"]["predicted_snr_db"][0]["low"] is None


def test_a_missing_stratum_value_goes_into_no_bin(tmp_path):
    frames = [labels(0, [tag("T0", 40, 40, distance_m=None), tag("T1", 100, 80, distance_m=3.0)])]
    s = sc.score(write_population(tmp_path / "ds", frames), perfect(frames))
    assert sum(b["n"] for b in s["strata"]["distance_m"]) == 1
    assert sum(b["n"] for b in s["strata"]["rows"]) == 2


def test_categorical_strata_score_subsets_of_images(dataset, frames):
    preds = perfect(frames)
    preds["images"][1]["detections"].append({"led_id": "T9", "centroid_px": [10.0, 10.0]})
    s = sc.score(dataset, preds)
    cams = {b["bin"]: b for b in s["strata"]["camera"]}
    assert set(cams) == {"generic640", "other"}
    assert (cams["generic640"]["images"], cams["generic640"]["n"]) == (2, 3)
    assert (cams["other"]["images"], cams["other"]["n"]) == (1, 3)
    assert cams["generic640"]["false_ids_per_frame"]["value"] == 0.5
    assert cams["other"]["false_ids_per_frame"]["value"] == 0
    q = {b["bin"]: b for b in s["strata"]["jpeg_quality"]}
    assert list(q) == ["q 90-100", "png"] and q["q 90-100"]["images"] == 1 and q["png"]["images"] == 2
    f = {b["bin"]: b for b in s["strata"]["foreign_lights"]}
    assert list(f) == ["none", "in view"]
    assert f["in view"]["precision"]["value"] == 0.5 and f["none"]["precision"]["value"] == 1
    n = {b["bin"]: b for b in s["strata"]["foreign_objects"]}   # foreign_count: 0, 1, 0
    assert list(n) == ["0", "1"] and (n["0"]["images"], n["1"]["images"]) == (2, 1)
    assert n["1"]["false_ids_per_frame"]["value"] == 1 and n["0"]["false_ids_per_frame"]["value"] == 0
    for name in sc.CATEGORICAL_STRATA:
        assert sum(b["images"] for b in s["strata"][name]) == s["images"]


def test_images_without_predictions_have_no_detections(dataset, frames):
    preds = perfect(frames)
    del preds["images"][2]
    preds["images"][0]["image"] = "./" + preds["images"][0]["image"]  # one spelling of a path
    s = sc.score(dataset, preds)
    assert s["images_without_predictions"] == 1 and s["images"] == 3
    assert s["true_positives"] == 3 and s["recall"]["value"] == pytest.approx(3 / 6)


def test_split_scores_only_its_images(tmp_path, frames):
    ds = write_population(tmp_path / "ds", frames, splits=["train", "test", "test"])
    s = sc.score(ds, perfect(frames), split="test")
    assert (s["images"], s["tags"], s["split"]) == (2, 4, "test")
    with pytest.raises(ParameterError, match="split"):
        sc.score(ds, perfect(frames), split="val")


@pytest.mark.parametrize(("mutate", "name"), [
    (lambda p: p["images"].append({"image": "images/999999.png", "detections": []}), "images[3].image"),
    (lambda p: p["images"][0]["detections"][0].update(centroid_px=[float("nan"), 1.0]),
     "images[0].detections[0].centroid_px"),
    (lambda p: p["images"][1]["detections"][0].update(centroid_px=[1.0]),
     "images[1].detections[0].centroid_px"),
    (lambda p: p["images"][0]["detections"][1].pop("led_id"), "images[0].detections[1]"),
    (lambda p: p["images"][0]["detections"][1].update(frequency_hz="x", led_id=None),
     "images[0].detections[1].frequency_hz"),
    (lambda p: p["images"].append(copy.deepcopy(p["images"][0])), "images[3].image"),
    (lambda p: p["images"][2].pop("detections"), "images[2].detections"),
    (lambda p: p.update(images={}), "predictions"),
    (lambda p: p.update(format="other"), "predictions.format"),
])
def test_bad_predictions_are_one_line_errors(dataset, frames, mutate, name):
    preds = perfect(frames)
    mutate(preds)
    with pytest.raises(ParameterError) as err:
        sc.score(dataset, preds)
    assert err.value.name == name and "\n" not in str(err.value)


def test_bad_datasets_are_one_line_errors(tmp_path, dataset, frames):
    with pytest.raises(ParameterError, match="existing vlcsim-population dataset folder"):
        sc.score(tmp_path / "missing", perfect(frames))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ParameterError, match="manifest.json"):
        sc.score(tmp_path / "empty", perfect(frames))
    with pytest.raises(ParameterError, match="predictions"):
        sc.score(dataset, tmp_path / "nope.json")
    (dataset / "labels" / "000001.json").write_text("{")
    with pytest.raises(ParameterError, match="000001.json"):
        sc.score(dataset, perfect(frames))
    m = json.loads((dataset / "manifest.json").read_text())
    (dataset / "manifest.json").write_text(json.dumps({**m, "format": "vlcsim-dataset"}))
    with pytest.raises(ParameterError, match="'vlcsim-dataset'"):
        sc.score(dataset, perfect(frames))


def test_score_reads_a_predictions_file(dataset, frames, tmp_path):
    path = sc.write_json(tmp_path / "p.json", perfect(frames))
    assert sc.score(dataset, path) == sc.score(dataset, perfect(frames))


# --- predictions from the detectors ----------------------------------------------------------------

@pytest.fixture(scope="module")
def banded(tmp_path_factory):
    """Two 320×240 frames of generic640, each with two bright banded discs (radius 25 px) of
    tags at 1000 and 2500 Hz (a safe plan: ``check_plan`` finds no conflict), and labels."""
    from vlcsim.detect.plans import check_plan
    from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
    from vlcsim.waveforms import Square

    cam = get_preset("generic640").scaled(320)
    plan = {"T0": 1000.0, "T1": 2500.0}
    assert check_plan(cam, list(plan.values()), exposure_s=1e-4).safe
    centres = [((90, 80), (230, 150)), ((240, 70), (70, 170))]
    frames, images = [], []
    for i, (c0, c1) in enumerate(centres):
        leds = [DiscLed(c0, 25, Square(1000.0, phase_rad=0.3 + i)),
                DiscLed(c1, 25, Square(2500.0, phase_rad=1.1 + i))]
        img = to_uint8(band_frame(cam, leds=leds, exposure_s=1e-4, ambient=0.05, noise_sigma=0.01,
                                  seed=i), white=1.0)
        images.append(np.stack([img] * 3, axis=-1))
        frames.append(labels(i, [tag("T0", *c0, area_px=math.pi * 625),
                                 tag("T1", *c1, frequency_hz=2500.0, area_px=math.pi * 625)],
                             camera=cam, candidates_hz=plan))
    return write_population(tmp_path_factory.mktemp("banded") / "ds", frames, images)


def test_predict_dataset_with_vlcsim_finds_both_tags(banded):
    preds = sc.predict_dataset(banded, detector="vlcsim")
    assert preds["format"] == "vlcsim-predictions" and preds["detector"] == "vlcsim"
    assert preds["errors"] == 0 and len(preds["images"]) == 2
    for entry in preds["images"]:
        assert sorted(d["led_id"] for d in entry["detections"]) == ["T0", "T1"]
    json.dumps(preds, allow_nan=False)
    s = sc.score(banded, preds)
    assert s["recall"]["value"] == 1 and s["precision"]["value"] == 1 and s["tags"] == 4
    assert s["centroid_error_px"]["p90"] < 1.0


def test_a_refused_image_is_counted_not_fatal(banded, monkeypatch):
    calls = []

    def picky(image, *, camera, candidates_hz, readout_axis):
        calls.append((camera.width, dict(candidates_hz), readout_axis))
        if len(calls) == 1:
            raise ParameterError("image", "tiny", "a larger image")
        return []

    monkeypatch.setitem(sc.DETECTORS, "vlcsim", picky)
    preds = sc.predict_dataset(banded)
    assert preds["errors"] == 1 and "error" in preds["images"][0]
    assert "error" not in preds["images"][1]
    assert calls[1] == (320, {"T0": 1000.0, "T1": 2500.0}, 0)
    with pytest.raises(ParameterError, match="detector"):
        sc.predict_dataset(banded, detector="nope")


# --- the command line ------------------------------------------------------------------------------

def vlcsim(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vlcsim.cli", *map(str, args)],
                          capture_output=True, text=True)


@pytest.mark.slow
def test_detect_dataset_then_score_json_is_one_document(banded, tmp_path):
    out = tmp_path / "pred.json"
    r = vlcsim("detect", "--dataset", banded, "--out", out, "--json", "--no-progress")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc == {"predictions": str(out), "images": 2, "detections": 4, "detector": "vlcsim",
                   "errors": 0}
    assert json.loads(out.read_text())["format"] == "vlcsim-predictions"
    r = vlcsim("score", banded, out, "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)  # fails on a table before, or a second document after
    assert s["recall"]["value"] == 1 and "recall" in r.stderr and "distance_m" in r.stderr


def test_score_table_goes_to_stdout_without_json(dataset, frames, tmp_path, capsys):
    path = sc.write_json(tmp_path / "p.json", perfect(frames))
    assert main(["score", str(dataset), str(path)]) == 0
    out = capsys.readouterr().out
    assert "recall" in out and "[16, inf)" in out and "in view" in out


@pytest.mark.parametrize("argv", [
    ["score", "{tmp}/missing", "{tmp}/p.json"],
    ["score", "{tmp}", "{tmp}/p.json"],
    ["detect", "{ds}/images/000000.png", "--dataset", "{ds}", "--out", "{tmp}/x.json"],
    ["detect", "{ds}/images/000000.png"],
    ["detect", "--dataset", "{ds}"],
    ["detect", "--dataset", "{ds}", "--out", "{tmp}/x.json", "--camera", "generic640"],
    ["detect", "--dataset", "{ds}", "--out", "{tmp}/x.json", "--window", "blackman"],
    ["detect", "{ds}/images/000000.png", "--camera", "generic640", "--out", "{tmp}/x.json"],
])
def test_cli_errors_are_one_line_exit_2(dataset, tmp_path, argv, capsys):
    argv = [a.format(tmp=tmp_path, ds=dataset) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"vlcsim {argv[0]}: error:") and "\n" not in err
    assert not (tmp_path / "x.json").exists()


def test_room_bootstrap_widens_the_interval_when_rooms_differ(tmp_path):
    """Two rooms of 5 images × 2 tags: every tag found in one, none in the other. Counted tag by
    tag, recall 0.5 has a Wilson interval of ±0.2; resampling whole rooms, it spans 0 to 1 (a
    resample of two copies of one room is all or nothing)."""
    frames, preds = [], []
    for i in range(10):
        lab = labels(i, [tag("T0", 40, 40), tag("T1", 100, 40)])
        lab["room"] = "roomA" if i < 5 else "roomB"
        frames.append(lab)
        found = i < 5
        preds.append({"image": lab["image"], "detections": [
            {"led_id": "T0", "centroid_px": [40.0, 40.0]},
            {"led_id": "T1", "centroid_px": [100.0, 40.0]}] if found else []})
    s = sc.score(write_population(tmp_path / "ds", frames), {"images": preds})
    r = s["recall"]
    assert r["value"] == 0.5 and r["n"] == 20 and r["rooms"] == 2
    assert r["high"] - r["low"] < 0.45
    assert r["room_low"] == 0.0 and r["room_high"] == 1.0
    assert s["false_ids_per_frame"]["room_low"] == s["false_ids_per_frame"]["room_high"] == 0.0
