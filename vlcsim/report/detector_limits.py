"""The detector's limits as curves, measured on a benchmark population beside their bounds.

On a ``vlcsim-population`` dataset (:mod:`vlcsim.population`: rooms with LEDs 2–15 m away,
foreign lights, openings and textured signs in view), vlcsim's detector runs with each decision
rule (``cfar``, the default, and the thesis's ``snr`` 14 dB rule); its predictions are matched to
the labels by :func:`vlcsim.score.match_image`. :func:`curves` then gives, per rule:

- the detection probability of the visible tags against the rows of their blob, their band
  periods and their predicted SNR (the labels' ``strata``, Eq. 3.6 of the sampled tone model),
  with Wilson 95% intervals, beside the **ideal detector's** probability for the same tags: a
  known-frequency test with the same false-alarm level against known noise, whose statistic is
  ``χ²₂(λ)/2`` with ``λ = 2·(SNR − 1)`` (Eq. 3.6's SNR is signal plus noise over noise), so
  ``P_D = Q_χ²₂(λ)(2·ln(C/α))`` for C candidates (:func:`ideal_detection_probability`);
- the relative frequency error of the found square-wave tags against their periods (median and
  90th percentile), beside the **Cramér–Rao bound** for a sinusoid of that Eq. 3.6 SNR over P
  periods: with Hann's ``SNR = A²N/(6σ²)``, Kay's ``var(ν̂) ≥ 12/((2π)²·η·N(N²−1))``,
  ``η = A²/(2σ²) = 3·SNR/N``, the relative σ is ``1/(π·P·√SNR)`` (:func:`frequency_crb_relative`;
  its median error is 0.674 σ);
- the false ids per frame against the foreign objects in view (the labels' ``foreign_count``),
  with Garwood intervals, all unmatched detections and the wrong ids among them
  (:func:`false_id_kind`); the ideal is none.

:func:`headline` gives the numbers the benchmark issue asks for: recall of tags with ≥ 2.5
periods and predicted SNR ≥ 14 dB, the frequency error with ≥ 3 periods, false ids with the
Wilson 95% upper bound of the frames that have one. The report entry (:func:`run`) builds a
population of its scale and draws the curves; ``experiments/detector_limits.py`` runs them on
the ≥ 2000-frame population of docs/detect.md.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row
from vlcsim.score import wilson

NAME = "detector_limits"
TITLE = "Beyond the thesis — the detector's limits on a benchmark population, beside their bounds"

#: Decision rules compared, with the :data:`vlcsim.score.DETECTORS` name of each.
RULES = {"cfar": "vlcsim", "snr": "vlcsim-snr"}

#: Bin edges of the curves (the last bin is open).
ROW_EDGES = (4, 8, 12, 16, 24, 32, 48, 64, 96, 128, 256)
PERIOD_EDGES = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0, 20.0)
SNR_EDGES = (-10.0, 0.0, 5.0, 10.0, 14.0, 17.0, 20.0, 25.0, 30.0, 40.0)
FOREIGN_TOP = 3

#: The headline's strata: tags with at least these periods and predicted SNR (dB), and the
#: periods from which the frequency error is reported.
RECALL_PERIODS, RECALL_SNR_DB, FREQUENCY_PERIODS = 2.5, 14.0, 3.0


def ideal_detection_probability(snr_db, *, candidates: int, false_alarm: float) -> np.ndarray:
    """Detection probability of the ideal known-frequency test at ``false_alarm`` per region over
    ``candidates`` candidates, for tags of Eq. 3.6 SNR ``snr_db`` (see module doc)."""
    from scipy.stats import ncx2

    snr = 10 ** (np.asarray(snr_db, dtype=np.float64) / 10)
    threshold = 2 * math.log(max(int(candidates), 1) / false_alarm)
    return ncx2.sf(threshold, 2, np.maximum(2 * (snr - 1), 1e-12))


def frequency_crb_relative(periods, snr_db) -> np.ndarray:
    """Cramér–Rao σ of the relative frequency error, ``1/(π·P·√SNR)`` (see module doc)."""
    snr = 10 ** (np.asarray(snr_db, dtype=np.float64) / 10)
    return 1 / (math.pi * np.asarray(periods, dtype=np.float64) * np.sqrt(snr))


def measure(dataset_dir, *, rules=tuple(RULES), progress: bool = False) -> dict:
    """Every visible tag's strata and, per rule, whether it was found and its relative frequency
    error; every frame's foreign objects and, per rule, its false ids.

    Returns ``{"tags": [...], "frames": [...], "false_alarm": α}``.
    """
    from vlcsim.detect.tone import FALSE_ALARM
    from vlcsim.score import _prediction, load_population, match_image, predict_dataset

    folder = Path(dataset_dir)
    _, labels = load_population(folder)
    by_image = {lab["image"]: lab for lab in labels}
    tags, frames = {}, {}
    for rule in rules:
        predictions = predict_dataset(folder, detector=RULES[rule], progress=progress)
        for entry in predictions["images"]:
            lab = by_image[entry["image"]]
            dets = entry["detections"]
            matched = match_image(lab, [_prediction("detection", d) for d in dets])
            frame = frames.setdefault(entry["image"], {
                "foreign_count": lab.get("foreign_count"),
                "candidates": len(lab.get("candidates_hz") or {})})
            frame[f"false_ids_{rule}"] = len(dets) - matched["true_positives"]
            used = {m["prediction"] for m in matched["tags"] if m["true_positive"]}
            kinds = [false_id_kind(lab, d) for j, d in enumerate(dets) if j not in used]
            for kind in FALSE_ID_KINDS:
                frame[f"false_ids_{rule}_{kind}"] = kinds.count(kind)
            for k, m in enumerate(matched["tags"]):
                t = m["tag"]
                record = tags.setdefault((entry["image"], k), _tag_record(t, frame["candidates"]))
                record[f"found_{rule}"] = m["true_positive"]
                peak = dets[m["prediction"]].get("peak_frequency_hz") if m["true_positive"] else None
                true = record["true_frequency_hz"]
                record[f"frequency_error_{rule}"] = (None if peak is None or true is None
                                                     else abs(peak - true) / true)
    return {"tags": list(tags.values()), "frames": list(frames.values()),
            "false_alarm": FALSE_ALARM, "rules": list(rules)}


#: What an unmatched detection lies on (:func:`false_id_kind`).
FALSE_ID_KINDS = ("foreign", "wrong_tag", "near_tag", "surface")

#: Radii of a tag (:func:`vlcsim.score.match_radius_px`) within which an unmatched detection
#: with the tag's id counts as ``near_tag`` (its glow, a second blob of it, a cut edge).
NEAR_RADII = 4.0


def false_id_kind(labels: dict, detection: dict) -> str:
    """What a detection that matched no target lies on: ``foreign`` (within a radius of a non-tag
    LED, or inside a foreign object's box: a foreign light, opening or sign named as a tag),
    ``wrong_tag`` (within a radius of a tag of another id: a misidentified tag), ``near_tag``
    (within :data:`NEAR_RADII` of a tag of its own id: its glow, a split blob, a cut border) or
    ``surface`` (none of these: a tag's light seen on a wall, a floor or in a reflection, which
    carries that tag's tone — a wrong position, not a wrong id)."""
    from vlcsim.score import match_radius_px

    c = np.asarray(detection["centroid_px"], dtype=np.float64)
    led_id = None if detection.get("led_id") is None else str(detection["led_id"])
    own = False
    for led in labels.get("leds", []):
        p = led.get("centroid_px") or led.get("mask_centroid_px")
        if p is None:
            continue
        d = float(np.hypot(*(np.asarray(p, dtype=np.float64) - c)))
        r = match_radius_px(led)
        if led.get("role") != "tag":
            if d <= r:
                return "foreign"
            continue
        same = led_id in {str(led.get("led_id")), str(led.get("channel"))}
        if d <= r and not same:
            return "wrong_tag"
        own |= same and d <= NEAR_RADII * r
    for obj in labels.get("foreign_objects", []):
        box = obj.get("bbox_px")
        if obj.get("in_view") and box and box[0] <= c[0] <= box[2] and box[1] <= c[1] <= box[3]:
            return "foreign"
    return "near_tag" if own else "surface"


def _tag_record(tag: dict, candidates: int) -> dict:
    strata = tag.get("strata") or {}
    wave = tag.get("waveform") or {}
    square = wave.get("kind") == "square"
    return {"rows": strata.get("rows"), "periods": strata.get("periods"),
            "snr_db": strata.get("predicted_snr_db"), "distance_m": strata.get("distance_m"),
            "candidates": candidates,
            "true_frequency_hz": (wave["frequency_hz"] * (1 + wave.get("frequency_error", 0.0))
                                  if square else None)}


def _binned(values, edges):
    """Bin index of each value (−1: outside / missing); the last bin is open-ended."""
    out = np.full(len(values), -1)
    for i, v in enumerate(values):
        if v is None or not math.isfinite(v) or v < edges[0]:
            continue
        out[i] = min(int(np.searchsorted(edges, v, side="right")) - 1, len(edges) - 1)
    return out


def curves(measured: dict) -> dict:
    """The curves of the module doc from :func:`measure`'s result."""
    from vlcsim.score import garwood

    tags, frames, rules = measured["tags"], measured["frames"], measured["rules"]
    alpha = measured["false_alarm"]
    snr = np.array([t["snr_db"] if t["snr_db"] is not None else np.nan for t in tags])
    ideal = np.array([ideal_detection_probability(s, candidates=t["candidates"],
                                                  false_alarm=alpha) if np.isfinite(s) else np.nan
                      for s, t in zip(snr, tags, strict=True)])
    out = {}
    for key, edges in (("rows", ROW_EDGES), ("periods", PERIOD_EDGES), ("snr_db", SNR_EDGES)):
        bins = _binned([t[key] for t in tags], edges)
        table = []
        for b in range(len(edges)):
            members = np.flatnonzero(bins == b)
            if members.size == 0:
                continue
            entry = {"low": edges[b], "high": edges[b + 1] if b + 1 < len(edges) else None,
                     "tags": int(members.size),
                     "ideal": float(np.nanmean(ideal[members])) if np.isfinite(ideal[members]).any()
                     else None}
            for rule in rules:
                entry[rule] = wilson(sum(bool(tags[i][f"found_{rule}"]) for i in members),
                                      int(members.size))
            table.append(entry)
        out[f"detection_vs_{key}"] = table
    bins = _binned([t["periods"] for t in tags], PERIOD_EDGES)
    table = []
    for b in range(len(PERIOD_EDGES)):
        members = [i for i in np.flatnonzero(bins == b) if tags[i]["true_frequency_hz"]]
        if not members:
            continue
        entry = {"low": PERIOD_EDGES[b],
                 "high": PERIOD_EDGES[b + 1] if b + 1 < len(PERIOD_EDGES) else None}
        for rule in rules:
            errors = [tags[i][f"frequency_error_{rule}"] for i in members
                      if tags[i][f"frequency_error_{rule}"] is not None]
            found = [i for i in members if tags[i][f"frequency_error_{rule}"] is not None]
            crb = frequency_crb_relative([tags[i]["periods"] for i in found],
                                         [tags[i]["snr_db"] for i in found]) if found else []
            entry[rule] = {"found": len(errors),
                           "median": float(np.median(errors)) if errors else None,
                           "p90": float(np.percentile(errors, 90)) if errors else None,
                           "crb_median": float(0.674 * np.median(crb)) if len(crb) else None}
        table.append(entry)
    out["frequency_error_vs_periods"] = table
    table = []
    for count in range(FOREIGN_TOP + 1):
        members = [f for f in frames if f["foreign_count"] is not None
                   and (min(int(f["foreign_count"]), FOREIGN_TOP) == count)]
        if not members:
            continue
        entry = {"foreign_objects": f"{count}+" if count == FOREIGN_TOP else str(count),
                 "frames": len(members)}
        for rule in rules:
            entry[rule] = garwood(sum(f[f"false_ids_{rule}"] for f in members), len(members))
            entry[f"{rule}_misidentified"] = garwood(
                sum(f[f"false_ids_{rule}_foreign"] + f[f"false_ids_{rule}_wrong_tag"]
                    for f in members), len(members))
        table.append(entry)
    out["false_ids_vs_foreign_objects"] = table
    return out


def headline(measured: dict) -> dict:
    """Per rule: recall of tags with ≥ 2.5 periods and predicted SNR ≥ 14 dB (Wilson 95%), the
    relative frequency error of the found square-wave tags with ≥ 3 periods (median, p90, p95,
    share ≤ 0.5%), false ids (count; frames with one, Wilson 95%) over all frames, by kind
    (:func:`false_id_kind`), and the misidentifications among them (``foreign`` and
    ``wrong_tag``: a wrong id, not a tag's light in a wrong place)."""
    tags, frames = measured["tags"], measured["frames"]
    strong = [t for t in tags if t["periods"] is not None and t["snr_db"] is not None
              and t["periods"] >= RECALL_PERIODS and t["snr_db"] >= RECALL_SNR_DB]
    out = {"frames": len(frames), "tags": len(tags), "strong_tags": len(strong)}
    for rule in measured["rules"]:
        errors = [t[f"frequency_error_{rule}"] for t in tags
                  if t["periods"] is not None and t["periods"] >= FREQUENCY_PERIODS
                  and t[f"frequency_error_{rule}"] is not None]
        false = [f[f"false_ids_{rule}"] for f in frames]
        misidentified = [f[f"false_ids_{rule}_foreign"] + f[f"false_ids_{rule}_wrong_tag"]
                         for f in frames]
        out[rule] = {
            "recall_strong": wilson(sum(bool(t[f"found_{rule}"]) for t in strong), len(strong)),
            "recall_all": wilson(sum(bool(t[f"found_{rule}"]) for t in tags), len(tags)),
            "frequency_error": {
                "found": len(errors),
                "median": float(np.median(errors)) if errors else None,
                "p90": float(np.percentile(errors, 90)) if errors else None,
                "p95": float(np.percentile(errors, 95)) if errors else None,
                "share_within_0.5%": (float(np.mean(np.asarray(errors) <= 0.005))
                                      if errors else None)},
            "false_ids": int(sum(false)),
            "frames_with_false_id": wilson(sum(v > 0 for v in false), len(frames)),
            "false_ids_by_kind": {k: int(sum(f[f"false_ids_{rule}_{k}"] for f in frames))
                                  for k in FALSE_ID_KINDS},
            "misidentifications": int(sum(misidentified)),
            "frames_with_misidentification": wilson(sum(v > 0 for v in misidentified),
                                                    len(frames))}
    return out


def plot(curve: dict, rules, path) -> Path:
    """The five curves in one figure (PNG)."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    styles = {"cfar": ("C0", "CFAR (default)"), "snr": ("C3", "14 dB rule (thesis)")}
    for ax, key, label in zip(axes.flat[:3], ("periods", "rows", "snr_db"),
                              ("band periods in the blob", "rows in the blob",
                               "predicted SNR (dB, Eq. 3.6)"), strict=True):
        table = curve[f"detection_vs_{key}"]
        x = np.arange(len(table))
        for rule in rules:
            colour, name = styles[rule]
            v = [e[rule]["value"] for e in table]
            lo = [e[rule]["value"] - e[rule]["low"] for e in table]
            hi = [e[rule]["high"] - e[rule]["value"] for e in table]
            ax.errorbar(x, v, yerr=[lo, hi], color=colour, marker="o", capsize=3, label=name)
        ax.plot(x, [e["ideal"] if e["ideal"] is not None else np.nan for e in table], "k--",
                label="ideal known-frequency test")
        ax.set_xticks(x, [f"{e['low']:g}–{e['high']:g}" if e["high"] is not None
                          else f"≥{e['low']:g}" for e in table], rotation=45, fontsize=8)
        ax.set_xlabel(label)
        ax.set_ylabel("detection probability")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    ax = axes.flat[3]
    table = curve["frequency_error_vs_periods"]
    x = np.arange(len(table))
    for rule in rules:
        colour, name = styles[rule]
        ax.semilogy(x, [e[rule]["median"] or np.nan for e in table], color=colour, marker="o",
                    label=f"{name}: median")
        ax.semilogy(x, [e[rule]["p90"] or np.nan for e in table], color=colour, ls=":",
                    label=f"{name}: 90th percentile")
    ax.semilogy(x, [e[rules[0]]["crb_median"] or np.nan for e in table], "k--",
                label="Cramér–Rao (median of |error|)")
    ax.axhline(0.005, color="grey", lw=0.8)
    ax.set_xticks(x, [f"{e['low']:g}–{e['high']:g}" if e["high"] is not None else f"≥{e['low']:g}"
                      for e in table], rotation=45, fontsize=8)
    ax.set_xlabel("band periods in the blob")
    ax.set_ylabel("relative frequency error")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    ax = axes.flat[4]
    table = curve["false_ids_vs_foreign_objects"]
    x = np.arange(len(table))
    for k, rule in enumerate(rules):
        colour, name = styles[rule]
        for key, marker, what in ((rule, "o", "all unmatched"),
                                  (f"{rule}_misidentified", "s", "wrong ids")):
            v = [e[key]["value"] for e in table]
            ax.errorbar(x + 0.1 * k + (0.2 if marker == "s" else 0.0), v,
                        yerr=[[e[key]["value"] - e[key]["low"] for e in table],
                              [e[key]["high"] - e[key]["value"] for e in table]],
                        color=colour, marker=marker, mfc="none" if marker == "s" else colour,
                        capsize=3, ls="none", label=f"{name}: {what}")
    ax.set_xticks(x, [f"{e['foreign_objects']}\n({e['frames']} frames)" for e in table])
    ax.set_xlabel("foreign objects in view (lights, openings, signs)")
    ax.set_ylabel("false ids per frame (Garwood 95%)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    axes.flat[5].axis("off")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def population_config(scale: str, seed: int):
    """The report's population: the generator's defaults at ``scale``'s size."""
    from vlcsim.population.config import population_config_from_dict

    rooms, views, images = pick(scale, (2, 1, 2), (12, 2, 3), (112, 3, 6))
    return population_config_from_dict({"generator": {
        "name": f"detector_limits_{scale}", "seed": 2026 + seed, "rooms": rooms,
        "views_per_room": views, "images_per_view": images, "spp": pick(scale, 1, 2, 4)}})


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Build the population of ``scale`` (``tiny`` 4 images, ``quick`` 72, ``full`` 2016), run
    both rules, draw the curves and tabulate the headline."""
    import shutil

    from vlcsim.population.dataset import write_population

    out_dir = Path(out_dir)
    dataset = out_dir / f"{NAME}_population"
    if dataset.exists():
        shutil.rmtree(dataset)
    write_population(population_config(scale, seed), dataset)
    measured = measure(dataset)
    curve = curves(measured)
    figure = plot(curve, measured["rules"], out_dir / f"{NAME}.png")
    head = headline(measured)
    rows = []
    for rule in measured["rules"]:
        h = head[rule]
        strong = h["recall_strong"]
        rows += [
            row(f"{rule}: recall, tags ≥ {RECALL_PERIODS:g} periods and ≥ {RECALL_SNR_DB:g} dB",
                None, strong["value"] if strong["n"] else 0.0, "fraction",
                f"{strong['n']} tags; Wilson 95% [{strong['low'] or 0:.3f}, {strong['high'] or 0:.3f}]"
                if strong["n"] else "no such tag at this scale: 0 reported"),
            row(f"{rule}: median frequency error, ≥ {FREQUENCY_PERIODS:g} periods", None,
                h["frequency_error"]["median"] or 0.0, "fraction",
                f"{h['frequency_error']['found']} found square-wave tags; p90 "
                f"{h['frequency_error']['p90'] or 0:.4f}"),
            row(f"{rule}: frames with a false id, Wilson 95% upper bound", None,
                h["frames_with_false_id"]["high"] or 0.0, "fraction",
                f"{h['false_ids']} false ids over {head['frames']} frames, by kind "
                f"{h['false_ids_by_kind']}"),
            row(f"{rule}: frames with a misidentification, Wilson 95% upper bound", None,
                h["frames_with_misidentification"]["high"] or 0.0, "fraction",
                f"{h['misidentifications']} wrong ids (on foreign objects or other tags)"),
        ]
    return Entry(NAME, TITLE, [figure], rows, command(NAME, scale, seed),
                 summary=f"{head['frames']} frames, {head['tags']} visible tags of a generated "
                         "population (vlcsim.population defaults); CFAR and the 14 dB rule")
