"""The scoring protocol for benchmark datasets (format ``vlcsim-population`` v1): detector
predictions (format ``vlcsim-predictions`` v1) against the labelled tags, with 95% intervals and
per-stratum breakdowns (``docs/score.md``).

:func:`score` matches each image's predictions to its visible tags, one to one: a prediction
may match a tag within ``r_t = max(3 px, ½·sqrt(area_px/π))`` of its projected centre whose id it
names (or, without an id, whose channel holds its frequency); the assignment takes the most
matches, then the least total distance (:func:`scipy.optimize.linear_sum_assignment`). Matched
predictions are true positives, the others false ids. Rates carry Wilson score intervals, the
false ids per frame Garwood's exact Poisson interval, the median centroid error a seeded
bootstrap interval.

:func:`predict_dataset` runs one of :data:`DETECTORS` on every image of a dataset and returns
its predictions in that format.
"""

from __future__ import annotations

import json
import math
import posixpath
from pathlib import Path

import numpy as np

from vlcsim.errors import ParameterError, check_choice
from vlcsim.population.dataset import FORMAT as DATASET_FORMAT  # the format the writer defines
from vlcsim.population.dataset import VERSION as DATASET_VERSION

FORMAT = "vlcsim-score"
VERSION = 1
PREDICTIONS_FORMAT = "vlcsim-predictions"
PREDICTIONS_VERSION = 1

#: A prediction matches a tag within ``max(MIN_RADIUS_PX, RADIUS_FRACTION·ρ_t)`` of its centre,
#: ``ρ_t = sqrt(area_px/π)`` the radius of the LED's image (px).
MIN_RADIUS_PX = 3.0
RADIUS_FRACTION = 0.5
RADIUS_RULE = "max(3 px, half the LED image radius)"

#: Two-sided confidence level of every interval.
CONFIDENCE = 0.95
#: Bootstrap of the median centroid error: resamples and the seed of numpy's default_rng.
BOOTSTRAP_RESAMPLES = 1000
BOOTSTRAP_SEED = 0
#: Most resampled values drawn at once by the bootstrap (bounds its memory).
BOOTSTRAP_CHUNK_VALUES = 2 ** 22

#: Tag-level numeric strata: the label's ``strata`` key → bin edges (bins ``[low, high)``).
NUMERIC_STRATA = {
    "distance_m": (0.0, 2.0, 4.0, 8.0, 16.0, math.inf),
    "rows": (0.0, 8.0, 16.0, 32.0, 64.0, 128.0, math.inf),
    "periods": (0.0, 1.0, 2.0, 4.0, 8.0, 16.0, math.inf),
    "predicted_snr_db": (-math.inf, 0.0, 7.0, 14.0, 21.0, 28.0, math.inf),
    "incidence_deg": (0.0, 15.0, 30.0, 45.0, 60.0, 90.0001),
}
#: Image-level categorical strata (every metric on the subset of images).
CATEGORICAL_STRATA = ("camera", "jpeg_quality", "foreign_lights", "foreign_objects")
#: Bins of the ``foreign_objects`` stratum (the labels' ``foreign_count``: foreign lights,
#: openings and textured surfaces in view): 0, 1, …, then this many or more.
FOREIGN_COUNT_TOP = 3
#: JPEG quality bins of the ``jpeg_quality`` stratum: below 50, then 50–59, …, 90–100 ("png":
#: lossless images).
JPEG_QUALITY_EDGES = (0, 50, 60, 70, 80, 90)


# --- the dataset and the predictions -------------------------------------------------------------

def load_population(dataset_dir) -> tuple[dict, list[dict]]:
    """The manifest and the labels of each of its images (manifest order) of a
    ``vlcsim-population`` dataset.

    A missing folder, a folder without a ``vlcsim-population`` v1 manifest, a missing or
    malformed labels file is a one-line :class:`ParameterError`.
    """
    folder = Path(dataset_dir)
    if not folder.is_dir():
        raise ParameterError("dataset", str(folder), f"an existing {DATASET_FORMAT} dataset folder")
    manifest = _read_json(folder / "manifest.json", "dataset",
                          f"a {DATASET_FORMAT} dataset folder with a manifest.json")
    fmt = manifest.get("format") if isinstance(manifest, dict) else None
    if fmt != DATASET_FORMAT:
        raise ParameterError("dataset", str(folder),
                             f"a {DATASET_FORMAT} dataset (its manifest's format is {fmt!r})")
    if manifest.get("version") != DATASET_VERSION:
        raise ParameterError("dataset", str(folder), f"{DATASET_FORMAT} version {DATASET_VERSION} "
                             f"(its manifest says {manifest.get('version')!r})")
    entries = manifest.get("images")
    if not isinstance(entries, list) or not all(isinstance(e, dict) and isinstance(e.get("labels"), str)
                                                for e in entries):
        raise ParameterError("dataset", str(folder), "a manifest whose images each name a labels file")
    labels = []
    for e in entries:
        path = folder / e["labels"]
        lab = _read_json(path, "labels", "a readable labels file (JSON)")
        if (not isinstance(lab, dict) or not isinstance(lab.get("image"), str)
                or not isinstance(lab.get("leds"), list)):
            raise ParameterError("labels", str(path), "vlcsim-population labels with image and leds")
        labels.append(lab)
    return manifest, labels


def load_predictions(predictions, images) -> tuple[dict, str | None]:
    """Validated predictions: ``({image: [(led_id, frequency_hz, (x, y)), …]}, detector)``.

    ``predictions`` is a path to a ``vlcsim-predictions`` JSON file or its loaded dict;
    ``images`` the dataset's image paths (relative to it) that predictions may name. An image
    not among them, a repeated image, a malformed entry or a non-finite centroid is a one-line
    :class:`ParameterError` naming the entry.
    """
    if not isinstance(predictions, dict):
        predictions = _read_json(Path(predictions), "predictions",
                                 f"a {PREDICTIONS_FORMAT} JSON file")
    if not isinstance(predictions, dict) or not isinstance(predictions.get("images"), list):
        raise ParameterError("predictions", _short(predictions), 'a JSON object with an "images" list')
    fmt, version = predictions.get("format"), predictions.get("version")
    if fmt is not None and fmt != PREDICTIONS_FORMAT:
        raise ParameterError("predictions.format", fmt, f"{PREDICTIONS_FORMAT!r} (or no format key)")
    if version is not None and version != PREDICTIONS_VERSION:
        raise ParameterError("predictions.version", version, f"{PREDICTIONS_VERSION} (or no version key)")
    detector = predictions.get("detector")
    known = {_norm(p) for p in images}
    out: dict = {}
    for i, entry in enumerate(predictions["images"]):
        where = f"images[{i}]"
        if not isinstance(entry, dict) or not isinstance(entry.get("image"), str):
            raise ParameterError(where, _short(entry), 'an object with an "image" path')
        image = _norm(entry["image"])
        if image not in known:
            raise ParameterError(f"{where}.image", entry["image"],
                                 "an image of the dataset (its path relative to it, e.g. images/000000.jpg)")
        if image in out:
            raise ParameterError(f"{where}.image", entry["image"], "each image at most once")
        dets = entry.get("detections")
        if not isinstance(dets, list):
            raise ParameterError(f"{where}.detections", _short(dets), "a list of detections")
        out[image] = [_prediction(f"{where}.detections[{j}]", d) for j, d in enumerate(dets)]
    return out, (None if detector is None else str(detector))


def _prediction(where: str, d) -> tuple:
    if not isinstance(d, dict):
        raise ParameterError(where, _short(d), 'an object with "centroid_px" and "led_id" or "frequency_hz"')
    c = d.get("centroid_px")
    if (not isinstance(c, list | tuple) or len(c) != 2
            or not all(_number(v) and math.isfinite(v) for v in c)):
        raise ParameterError(f"{where}.centroid_px", _short(c), "[x, y], two finite numbers (px)")
    led_id, freq = d.get("led_id"), d.get("frequency_hz")
    if led_id is not None and (isinstance(led_id, bool) or not isinstance(led_id, str | int)):
        raise ParameterError(f"{where}.led_id", _short(led_id), "a string, an integer or null")
    if freq is not None and not (_number(freq) and math.isfinite(freq)):
        raise ParameterError(f"{where}.frequency_hz", _short(freq), "a finite number (Hz) or null")
    if led_id is None and freq is None:
        raise ParameterError(where, _short(d), "a led_id or a frequency_hz")
    return (None if led_id is None else str(led_id), None if freq is None else float(freq),
            (float(c[0]), float(c[1])))


# --- matching --------------------------------------------------------------------------------------

def target_tags(labels: dict) -> list[dict]:
    """The image's ground-truth targets: its ``role == "tag"`` LEDs that are visible and have a
    projected centre."""
    return [t for t in labels["leds"] if isinstance(t, dict) and t.get("role") == "tag"
            and t.get("visible") is True and t.get("centroid_px") is not None]


def match_radius_px(tag: dict) -> float:
    """``r_t = max(MIN_RADIUS_PX, RADIUS_FRACTION·sqrt(area_px/π))`` (px)."""
    area = tag.get("area_px") or 0.0
    return max(MIN_RADIUS_PX, RADIUS_FRACTION * math.sqrt(max(float(area), 0.0) / math.pi))


def identity_ok(prediction: tuple, tag: dict) -> bool:
    """Whether a prediction ``(led_id, frequency_hz, centroid)`` names the tag: its ``led_id``
    equals the tag's or its ``channel`` (the key of the room's ``candidates_hz`` a detector
    reports where tags share frequencies), as strings, or, without one, its frequency lies in
    ``channel_hz``."""
    led_id, freq, _ = prediction
    if led_id is not None:
        return led_id in {str(tag.get("led_id")), str(tag.get("channel", tag.get("led_id")))}
    channel = tag.get("channel_hz")
    return channel is not None and float(channel[0]) <= freq <= float(channel[1])


def assign(distance: np.ndarray, allowed: np.ndarray) -> list[tuple[int, int]]:
    """One-to-one pairs ``(row, column)`` among the ``allowed`` ones: the most pairs, then the
    least total ``distance``. A forbidden pair costs more than any set of allowed ones together
    (:func:`scipy.optimize.linear_sum_assignment`), and is dropped from the result."""
    from scipy.optimize import linear_sum_assignment

    if not allowed.any():
        return []
    big = (float(distance[allowed].max()) + 1.0) * (min(allowed.shape) + 1)
    cost = np.where(allowed, distance, big)
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if allowed[r, c]]


def match_image(labels: dict, predictions: list[tuple]) -> dict:
    """Match one image's predictions to its target tags.

    Returns ``{"tags": [{"tag", "true_positive", "error_px", "prediction", "position_match",
    "id_correct"}], "predictions": n, "true_positives": n}``: per target (in label order)
    whether a prediction matched it (with the distance, px, and that prediction's index), and
    whether the position-only matching gave it a prediction with the right id.
    """
    tags = target_tags(labels)
    n, m = len(tags), len(predictions)
    result = [{"tag": t, "true_positive": False, "error_px": None, "prediction": None,
               "position_match": False, "id_correct": False} for t in tags]
    if n and m:
        truth = np.array([[float(v) for v in t["centroid_px"]] for t in tags])
        pred = np.array([p[2] for p in predictions])
        distance = np.hypot(*(truth[:, None, :] - pred[None, :, :]).transpose(2, 0, 1))
        near = distance <= np.array([match_radius_px(t) for t in tags])[:, None]
        named = np.array([[identity_ok(p, t) for p in predictions] for t in tags])
        for i, j in assign(distance, near & named):
            result[i]["true_positive"], result[i]["error_px"] = True, float(distance[i, j])
            result[i]["prediction"] = j
        for i, j in assign(distance, near):
            result[i]["position_match"], result[i]["id_correct"] = True, bool(named[i, j])
    return {"tags": result, "predictions": m,
            "true_positives": sum(r["true_positive"] for r in result)}


# --- intervals -------------------------------------------------------------------------------------

def _z() -> float:
    from scipy.stats import norm

    return float(norm.ppf(0.5 + CONFIDENCE / 2))


def wilson(k: int, n: int) -> dict:
    """``{"value", "low", "high", "n"}``: the rate k/n with its Wilson score interval at
    :data:`CONFIDENCE`; values null when n = 0."""
    if n == 0:
        return {"value": None, "low": None, "high": None, "n": 0}
    z, p = _z(), k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return {"value": p, "low": low, "high": high, "n": n}


def garwood(k: int, frames: int) -> dict:
    """``{"value", "low", "high", "n"}``: the rate k/frames (events per frame) with the exact
    Poisson (Garwood) interval on k, ``[χ²(α/2; 2k)/2, χ²(1−α/2; 2k+2)/2]``, over frames; values
    null when frames = 0."""
    from scipy.stats import chi2

    if frames == 0:
        return {"value": None, "low": None, "high": None, "n": 0}
    alpha = 1 - CONFIDENCE
    low = 0.0 if k == 0 else float(chi2.ppf(alpha / 2, 2 * k)) / 2
    high = float(chi2.ppf(1 - alpha / 2, 2 * (k + 1))) / 2
    return {"value": k / frames, "low": low / frames, "high": high / frames, "n": frames}


def error_summary(errors_px) -> dict:
    """``{"median", "p90", "median_low", "median_high", "n"}`` of centroid errors (px): the
    median's interval is the percentile bootstrap at :data:`CONFIDENCE`
    (:data:`BOOTSTRAP_RESAMPLES` resamples, ``numpy.random.default_rng(BOOTSTRAP_SEED)``)."""
    e = np.asarray(errors_px, dtype=np.float64)
    n = e.size
    if n == 0:
        return {"median": None, "p90": None, "median_low": None, "median_high": None, "n": 0}
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    chunk = max(1, BOOTSTRAP_CHUNK_VALUES // n)
    medians = []
    for start in range(0, BOOTSTRAP_RESAMPLES, chunk):
        rows = min(chunk, BOOTSTRAP_RESAMPLES - start)
        medians.append(np.median(e[rng.integers(0, n, size=(rows, n))], axis=1))
    medians = np.concatenate(medians)
    alpha = 1 - CONFIDENCE
    low, high = np.percentile(medians, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return {"median": float(np.median(e)), "p90": float(np.percentile(e, 90)),
            "median_low": float(low), "median_high": float(high), "n": int(n)}


# --- the score -------------------------------------------------------------------------------------

def score(dataset_dir, predictions, *, split: str | None = None) -> dict:
    """Score predictions on a ``vlcsim-population`` dataset (``docs/score.md``).

    Parameters
    ----------
    dataset_dir : path
        The dataset folder (``manifest.json``, ``labels/``).
    predictions : path or dict
        A ``vlcsim-predictions`` v1 document (or its file). An image it does not list has no
        detections (counted in ``images_without_predictions``).
    split : str, optional
        Score only this split's images (predictions for the other images are ignored).

    Returns
    -------
    dict
        ``format``, ``version``, ``dataset``, ``split``, ``detector``, the counts ``images``,
        ``tags``, ``predictions``, ``true_positives``, ``false_ids``,
        ``images_without_predictions``, ``matching`` (the rule), the metrics ``recall``,
        ``precision``, ``false_ids_per_frame``, ``id_accuracy`` (each ``{"value", "low",
        "high", "n"}``) and ``centroid_error_px`` (px), and ``strata``.
    """
    manifest, all_labels = load_population(dataset_dir)
    preds, detector = load_predictions(predictions, [lab["image"] for lab in all_labels])
    labels = all_labels
    if split is not None:
        check_choice("split", split, sorted({str(e.get("split")) for e in manifest["images"]}))
        labels = [lab for e, lab in zip(manifest["images"], all_labels, strict=True)
                  if e.get("split") == split]
    frames = []
    for lab in labels:
        key = _norm(lab["image"])
        frame = match_image(lab, preds.get(key, []))
        frame["labels"], frame["has_predictions"] = lab, key in preds
        frames.append(frame)
    tags = [t for f in frames for t in f["tags"]]
    overall = _metrics(tags, frames)
    for key, interval in room_bootstrap(frames).items():
        if overall[key] is not None:
            overall[key] = {**overall[key], **interval}
    n_pred = sum(f["predictions"] for f in frames)
    n_tp = sum(f["true_positives"] for f in frames)
    return {
        "format": FORMAT, "version": VERSION, "dataset": str(dataset_dir), "split": split,
        "detector": detector, "images": len(frames), "tags": len(tags), "predictions": n_pred,
        "true_positives": n_tp, "false_ids": n_pred - n_tp,
        "images_without_predictions": sum(not f["has_predictions"] for f in frames),
        "matching": {"radius_rule": RADIUS_RULE, "min_radius_px": MIN_RADIUS_PX,
                     "radius_fraction": RADIUS_FRACTION,
                     "identity": "led_id equal to the tag's led_id or channel (as strings), or "
                                 "without led_id frequency_hz in the tag's channel_hz [lo, hi]",
                     "assignment": "one-to-one per image: most matches, then least total distance "
                                   "(scipy.optimize.linear_sum_assignment)",
                     "confidence": CONFIDENCE, "bootstrap_resamples": BOOTSTRAP_RESAMPLES,
                     "bootstrap_seed": BOOTSTRAP_SEED},
        **overall,
        "strata": _strata(frames),
    }


def room_bootstrap(frames: list[dict]) -> dict:
    """``{metric: {"room_low", "room_high", "rooms"}}``: 95% intervals of recall, precision and
    false ids per frame from a bootstrap over the rooms (whole rooms resampled with
    replacement, :data:`BOOTSTRAP_RESAMPLES` times, seeded). A room's images share its layout,
    lights and camera, so they are not independent draws: these intervals, wider than the
    Wilson/Garwood ones that count every tag and image as its own draw, are the ones to compare
    two populations or two detectors on. Empty without a ``room`` label or with one room."""
    rooms: dict = {}
    for f in frames:
        room = f["labels"].get("room")
        if room is None:
            return {}
        counts = rooms.setdefault(str(room), np.zeros(4))
        counts += (len(f["tags"]), sum(t["true_positive"] for t in f["tags"]), f["predictions"], 1)
    if len(rooms) < 2:
        return {}
    table = np.array(list(rooms.values()))                       # tags, tp, predictions, frames
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    picks = rng.integers(0, len(table), (BOOTSTRAP_RESAMPLES, len(table)))
    sums = table[picks].sum(axis=1)
    tags, tp, pred, images = sums.T
    with np.errstate(invalid="ignore", divide="ignore"):
        samples = {"recall": tp / tags, "precision": tp / pred, "false_ids_per_frame": (pred - tp) / images}
    tail = 100 * (1 - CONFIDENCE) / 2
    out = {}
    for key, values in samples.items():
        values = values[np.isfinite(values)]
        if values.size:
            low, high = np.percentile(values, [tail, 100 - tail])
            out[key] = {"room_low": float(low), "room_high": float(high), "rooms": len(table)}
    return out


def _metrics(tags: list[dict], frames: list[dict] | None) -> dict:
    """The metrics over ``tags`` (their outcomes from :func:`match_image`); precision and false
    ids only with ``frames`` (all predictions of those images), else null."""
    positioned = [t for t in tags if t["position_match"]]
    out = {"recall": wilson(sum(t["true_positive"] for t in tags), len(tags)),
           "precision": None, "false_ids_per_frame": None,
           "id_accuracy": wilson(sum(t["id_correct"] for t in positioned), len(positioned)),
           "centroid_error_px": error_summary([t["error_px"] for t in tags if t["true_positive"]])}
    if frames is not None:
        n_pred = sum(f["predictions"] for f in frames)
        n_tp = sum(f["true_positives"] for f in frames)
        out["precision"] = wilson(n_tp, n_pred)
        out["false_ids_per_frame"] = garwood(n_pred - n_tp, len(frames))
    return out


def _strata(frames: list[dict]) -> dict:
    out = {}
    for name, edges in NUMERIC_STRATA.items():
        bins = []
        for low, high in zip(edges[:-1], edges[1:], strict=True):
            members = [(i, t) for i, f in enumerate(frames) for t in f["tags"]
                       if _in_bin(_stratum_value(t["tag"], name), low, high)]
            tags = [t for _, t in members]
            bins.append({"bin": f"[{low:g}, {high:g})", "low": _edge(low), "high": _edge(high),
                         "n": len(tags), "images": len({i for i, _ in members}),
                         **_metrics(tags, None)})
        out[name] = bins
    for name in CATEGORICAL_STRATA:
        groups: dict = {}
        for f in frames:
            value = _category(f["labels"], name)
            if value is not None:
                groups.setdefault(value, []).append(f)
        bins = []
        for value in sorted(groups, key=_category_order):
            members = groups[value]
            tags = [t for f in members for t in f["tags"]]
            bins.append({"bin": value, "low": None, "high": None, "n": len(tags),
                         "images": len(members), **_metrics(tags, members)})
        out[name] = bins
    return out


def _stratum_value(tag: dict, name: str) -> float | None:
    strata = tag.get("strata")
    value = strata.get(name) if isinstance(strata, dict) else None
    return float(value) if _number(value) and not math.isnan(value) else None


def _in_bin(value: float | None, low: float, high: float) -> bool:
    return value is not None and low <= value < high


def _edge(x: float) -> float | None:
    """A bin edge for JSON: infinite edges (unbounded bins) are null."""
    return float(x) if math.isfinite(x) else None


def _category(labels: dict, name: str) -> str | None:
    """The image's bin of a categorical stratum (None: no bin)."""
    if name == "camera":
        value = labels.get("camera_name")
        return None if value is None else str(value)
    if name == "jpeg_quality":
        if "jpeg_quality" not in labels:
            return None
        q = labels["jpeg_quality"]
        if q is None:
            return "png"
        if not _number(q):
            return str(q)
        low = next(e for e in reversed(JPEG_QUALITY_EDGES) if q >= e)
        if low < JPEG_QUALITY_EDGES[1]:
            return f"q < {JPEG_QUALITY_EDGES[1]}"
        return f"q {low}-{100 if low == JPEG_QUALITY_EDGES[-1] else low + 9}"
    if name == "foreign_lights":
        value = labels.get("foreign_in_view")
        return None if not isinstance(value, list) else "in view" if value else "none"
    if name == "foreign_objects":
        value = labels.get("foreign_count")
        if not _number(value):
            return None
        return str(int(value)) if value < FOREIGN_COUNT_TOP else f"{FOREIGN_COUNT_TOP}+"
    raise ParameterError("stratum", name, "one of " + ", ".join(CATEGORICAL_STRATA))


def _category_order(value: str):
    """Bins in a readable order: numbers and quality ranges ascending, then names ("none" before
    "in view", "png" last)."""
    try:
        return (0, float(value), "")
    except ValueError:
        pass
    if value.startswith("q "):
        return (0, 0.0 if value.startswith("q <") else float(value[2:].split("-")[0]), "")
    return (1, {"none": 0.0, "png": 2.0}.get(value, 1.0), value)


# --- predictions from vlcsim's detectors -----------------------------------------------------------

def _detect_vlcsim(image, *, camera, candidates_hz, readout_axis):
    from vlcsim.detect import detect

    return detect(image, camera=camera, candidates_hz=candidates_hz, readout_axis=readout_axis)


def _detect_vlcsim_snr(image, *, camera, candidates_hz, readout_axis):
    from vlcsim.detect import detect

    return detect(image, camera=camera, candidates_hz=candidates_hz, readout_axis=readout_axis,
                  decision="snr")


def _detect_luxapose(image, *, camera, candidates_hz, readout_axis):
    from vlcsim.detect.luxapose import detect_luxapose

    return detect_luxapose(image, camera=camera, candidates_hz=candidates_hz,
                           readout_axis=readout_axis)


#: Detectors :func:`predict_dataset` can run: name → ``f(image, *, camera, candidates_hz,
#: readout_axis)`` returning objects with ``led_id``, ``frequency_hz`` and ``centroid_px``:
#: vlcsim's detector with its default (CFAR) rule, with the thesis's 14 dB rule
#: (``vlcsim-snr``), and the Luxapose baseline.
DETECTORS = {"vlcsim": _detect_vlcsim, "vlcsim-snr": _detect_vlcsim_snr,
             "luxapose": _detect_luxapose}


def predict_dataset(dataset_dir, *, detector: str = "vlcsim", progress: bool = False) -> dict:
    """Run a detector of :data:`DETECTORS` on every image of a ``vlcsim-population`` dataset.

    Each image is read with :func:`vlcsim.io.read_image` and given the camera of its labels
    (:func:`vlcsim.camera.camera_from_dict`, already at the image's size), the room's tag plan
    ``candidates_hz`` and ``readout_axis`` (an image whose room has no tag plan gets no
    detections). An image the detector (or the reader) refuses with a
    :class:`ParameterError` gets no detections and its one-line message under ``error``.

    Returns
    -------
    dict
        A ``vlcsim-predictions`` v1 document: ``format``, ``version``, ``detector``,
        ``dataset``, ``images`` (``[{"image", "detections": [{"led_id", "frequency_hz",
        "centroid_px", …}]}]``) and ``errors`` (the number of refused images).
    """
    from tqdm import tqdm

    from vlcsim.camera import camera_from_dict
    from vlcsim.io import read_image

    check_choice("detector", detector, sorted(DETECTORS))
    run = DETECTORS[detector]
    folder = Path(dataset_dir)
    _, labels = load_population(folder)
    images, errors = [], 0
    for lab in tqdm(labels, unit="image", desc=detector, disable=not progress):
        entry = {"image": lab["image"], "detections": []}
        if not lab.get("candidates_hz"):
            images.append(entry)     # a room without tags: nothing to identify
            continue
        try:
            image = read_image(folder / lab["image"])
            found = run(image, camera=camera_from_dict(lab["camera"]),
                        candidates_hz=lab.get("candidates_hz"), readout_axis=lab.get("readout_axis", 0))
            entry["detections"] = [_detection_dict(d) for d in found]
        except ParameterError as err:
            entry["error"] = str(err)
            errors += 1
        images.append(entry)
    return {"format": PREDICTIONS_FORMAT, "version": PREDICTIONS_VERSION, "detector": detector,
            "dataset": str(folder), "images": images, "errors": errors}


def _detection_dict(d) -> dict:
    led_id = d.led_id
    if isinstance(led_id, np.integer):
        led_id = int(led_id)
    elif led_id is not None and (isinstance(led_id, bool) or not isinstance(led_id, str | int)):
        led_id = str(led_id)
    out = {"led_id": led_id, "frequency_hz": float(d.frequency_hz),
           "centroid_px": [float(v) for v in d.centroid_px]}
    for key in ("snr_db", "peak_frequency_hz", "p_value", "frequency_sigma_hz"):
        value = getattr(d, key, None)
        if value is not None and math.isfinite(value):
            out[key] = float(value)
    return out


def write_json(path, obj) -> Path:
    """Write ``obj`` as JSON, atomically (:func:`vlcsim.io.atomic_path`)."""
    from vlcsim.io import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    return Path(path)


# --- helpers ---------------------------------------------------------------------------------------

def _read_json(path: Path, name: str, expected: str):
    """A JSON file read through :func:`vlcsim.io.read_input_text` (a regular UTF-8 file within
    the ``json`` bound: never ``/dev/zero`` or a FIFO); any problem is one line naming ``name``."""
    from vlcsim.io import read_input_text

    try:
        text = read_input_text(path, kind="json", name=name)
    except ParameterError as err:
        detail = "no such file" if err.expected.startswith("an existing") else err.expected
        raise ParameterError(name, str(path), f"{expected} ({detail})") from None
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as err:
        detail = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ParameterError(name, str(path), f"{expected} ({detail})") from None


def _norm(image: str) -> str:
    """An image path relative to the dataset, in one spelling (``./images/a.png`` →
    ``images/a.png``)."""
    return posixpath.normpath(image.replace("\\", "/"))


def _number(v) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


def _short(value, limit: int = 80) -> str:
    """A value for a one-line message: its JSON text, cut to ``limit`` characters."""
    try:
        text = json.dumps(value, default=str)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[:limit - 1] + "…"
