"""How far each real LED's centroid, and the photo's fix, move under small perturbations of the photo.

    .venv/bin/python experiments/centroid_stability.py [--quick] [--threshold-fraction F]
                                                       [--merge-gap-periods N] [--json]

For each photo in ``../shared/real/luxapose/`` the photo is located as ``vlcsim locate`` does
(:func:`vlcsim.positioning.locate.locate_photo` against ``experiments/luxapose_rig_map.toml``),
then again after each perturbation:

* ``jpeg``: recompressed at quality 70, 75, 80, 85, 90, 95 (Pillow, 4:2:0 like the photos);
* ``crop``: the frame less two rows and columns, shifted by 0–2 px each way (9 offsets;
  ``crop_px`` keeps the camera's intrinsics, the centroids are shifted back);
* ``gain``: the linearised (sRGB) image times 0.7, 0.8, 0.9, 1.1, 1.2, 1.3, clipped and
  re-encoded at quality 95 (an exposure change, saturated pixels stay saturated).

``--quick``: 2 qualities, 4 offsets, 2 gains. Per LED it prints the RMS and largest move of the
centroid along each image axis (``*`` marks the readout axis) against the σ of the centroid
model (:func:`vlcsim.positioning.uncertainty.centroid_sigma_px`) and against its floor alone
(the hidden-edge part is an unknown offset that perturbations do not sample), the changes of
centroid method and of hidden readout ends, and the runs that miss the LED. The floor's two constants
(:data:`~vlcsim.positioning.uncertainty.FLOOR_PX`, ``FLOOR_PER_DIAMETER``) are fitted to the RMS
moves of the stable LED axes (RMS under :data:`UNSTABLE_PX`; the others are listed). Per photo: the
fix's RMS move per world axis against the σ of its covariance, and its mean NEES. The two exact
P3P solutions of a three-LED photo are followed by nearest position. ``--threshold-fraction`` and
``--merge-gap-periods`` (band periods of the lowest tag) change the detector's blob search, to
measure proposed fixes. With ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.errors import ParameterError  # noqa: E402
from vlcsim.io import print_json, read_image  # noqa: E402
from vlcsim.isp import decode_jpeg, encode_jpeg  # noqa: E402
from vlcsim.positioning.locate import load_map, locate_photo  # noqa: E402
from vlcsim.positioning.uncertainty import FLOOR_PER_DIAMETER, FLOOR_PX  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "real" / "luxapose"
MAP = ROOT / "experiments" / "luxapose_rig_map.toml"
PHOTOS = ("small_blob.jpg", "2014-02-27--18-15-03-62.jpg")

QUALITIES = (70, 75, 80, 85, 90, 95)
OFFSETS = tuple((dx, dy) for dy in range(3) for dx in range(3))
GAINS = (0.7, 0.8, 0.9, 1.1, 1.2, 1.3)
#: An LED axis whose RMS move exceeds this (px) is unstable (a blob that splits or merges).
UNSTABLE_PX = 3.0
QUICK = {"qualities": (70, 95), "offsets": ((0, 1), (2, 1), (1, 0), (1, 2)), "gains": (0.7, 1.3)}


def gain_lut(gain: float) -> np.ndarray:
    """8-bit sRGB code → the code of ``gain`` × its linear value (clipped to white)."""
    x = np.arange(256) / 255.0
    lin = np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4) * gain
    lin = np.clip(lin, 0.0, 1.0)
    out = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    return np.round(255 * out).astype(np.uint8)


def perturbations(image, *, qualities, offsets, gains):
    """``(family, label, image, crop_px, (dx, dy))`` for every perturbation of ``image``."""
    h, w = image.shape[:2]
    for q in qualities:
        yield "jpeg", f"q{q}", decode_jpeg(encode_jpeg(image, quality=q)), None, (0, 0)
    for dx, dy in offsets:
        yield ("crop", f"crop{dx}{dy}", image[dy:h - 2 + dy, dx:w - 2 + dx],
               (dx, dy, w - 2, h - 2), (dx, dy))
    for g in gains:
        yield ("gain", f"gain{g:g}", decode_jpeg(encode_jpeg(gain_lut(g)[image], quality=95)),
               None, (0, 0))


def nearest(solutions, position):
    return min(solutions, key=lambda s: float(np.linalg.norm(s.position_m - position)))


def measure(path, leds, camera, *, options, plan) -> dict:
    """The photo's base detections and fix, and every perturbation's moves."""
    image = read_image(path)
    base = locate_photo(image, leds, camera, detect_options=options)
    fix = base.located.best
    rows = []
    for family, label, img, crop, (dx, dy) in perturbations(image, **plan):
        try:
            photo = locate_photo(img, leds, camera, crop_px=crop, detect_options=options)
        except ParameterError as err:
            rows.append({"family": family, "label": label, "error": str(err)})
            continue
        moves = {}
        for k, d in photo.detections.items():
            if k not in base.detections:
                moves[k] = {"new": True}
                continue
            b = base.detections[k]
            moves[k] = {"delta_px": [d.centroid_px[0] + dx - b.centroid_px[0],
                                     d.centroid_px[1] + dy - b.centroid_px[1]],
                        "centroid_method": d.centroid_method,
                        "readout_edges_hidden": list(d.readout_edges_hidden)}
        near = nearest(photo.located.solutions, fix.position_m)
        rows.append({"family": family, "label": label, "leds": moves,
                     "missing": sorted(set(base.detections) - set(photo.detections)),
                     "fix_delta_m": (near.position_m - fix.position_m).tolist()})
    return {"base": base, "rows": rows}


def summarise(name, result) -> dict:
    base, rows = result["base"], result["rows"]
    fix = base.located.best
    leds = {}
    for k, d in base.detections.items():
        sigma = np.array(fix.centroid_sigma_px[k])
        deltas = {fam: np.array([r["leds"][k]["delta_px"] for r in rows
                                 if r["family"] == fam and "delta_px" in r.get("leds", {}).get(k, {})])
                  for fam in ("jpeg", "crop", "gain")}
        every = np.concatenate([v for v in deltas.values() if v.size]).reshape(-1, 2)
        rms = np.sqrt(np.mean(every ** 2, axis=0))
        diameter = float(np.sqrt(4 * d.area_px / np.pi))
        flips = sum(r["leds"][k]["centroid_method"] != d.centroid_method for r in rows
                    if "delta_px" in r.get("leds", {}).get(k, {}))
        hidden = sum(r["leds"][k]["readout_edges_hidden"] != list(d.readout_edges_hidden)
                     for r in rows if "delta_px" in r.get("leds", {}).get(k, {}))
        leds[k] = {"centroid_method": d.centroid_method, "readout_axis": d.readout_axis,
                   "area_px": d.area_px, "diameter_px": diameter,
                   "readout_edges_hidden": list(d.readout_edges_hidden),
                   "sigma_model_px": sigma.tolist(), "rms_move_px": rms.tolist(),
                   "rms_move_px_by_family": {f: np.sqrt(np.mean(v ** 2, axis=0)).tolist()
                                             for f, v in deltas.items() if v.size},
                   "max_move_px": np.max(np.abs(every), axis=0).tolist(),
                   "rms_over_sigma": (rms / sigma).tolist(),
                   "rms_over_floor": (rms / np.hypot(FLOOR_PX, FLOOR_PER_DIAMETER
                                                     * diameter)).tolist(),
                   "method_flips": int(flips), "hidden_changes": int(hidden),
                   "missing": sum(k in r.get("missing", []) for r in rows), "runs": len(every)}
    deltas = np.array([r["fix_delta_m"] for r in rows if "fix_delta_m" in r]).reshape(-1, 3)
    cov = fix.position_covariance_m2
    nees = [float(e @ np.linalg.solve(cov, e)) for e in deltas] if np.all(np.isfinite(cov)) else []
    return {"photo": name, "method": base.located.method, "leds_used": list(base.located.leds),
            "fix_m": fix.position_m.tolist(), "position_sigma_m": fix.position_sigma_m.tolist(),
            "reprojection_rms_px": fix.reprojection_rms_px,
            "fix_rms_move_m": np.sqrt(np.mean(deltas ** 2, axis=0)).tolist(),
            "fix_max_move_m": np.max(np.abs(deltas), axis=0).tolist(),
            "fix_mean_nees": float(np.mean(nees)) if nees else None,
            "runs": len(rows), "failed": sum("error" in r for r in rows), "leds": leds,
            "perturbations": rows}


def fit_floor(summaries) -> dict:
    """Least-squares fit (in log) of ``√(a² + (k·D)²)`` to the stable LED axes' RMS moves."""
    import scipy.optimize

    stable, unstable = [], []
    for s in summaries:
        for k, e in s["leds"].items():
            for axis, rms in enumerate(e["rms_move_px"]):
                if rms < UNSTABLE_PX:
                    stable.append((e["diameter_px"], rms))
                else:
                    unstable.append(f"{s['photo']} {k} {'xy'[axis]} ({rms:.1f} px)")
    d, r = np.array(stable).T

    def residual(p):
        return np.log(r) - 0.5 * np.log(p[0] ** 2 + (p[1] * d) ** 2)

    a, k = np.abs(scipy.optimize.least_squares(residual, [0.3, 0.003]).x)
    ratio = r / np.hypot(FLOOR_PX, FLOOR_PER_DIAMETER * d)
    return {"stable": len(r), "floor_px": float(a), "per_diameter": float(k),
            "ratio_median": float(np.median(ratio)), "ratio_p90": float(np.percentile(ratio, 90)),
            "unstable": unstable}


def print_table(s) -> None:
    f = sys.stdout
    print(f"\n{s['photo']}: method {s['method']}, fix {np.round(s['fix_m'], 4).tolist()} m, "
          f"RMS {s['reprojection_rms_px']:.2f} px, {s['runs']} perturbations "
          f"({s['failed']} failed)", file=f)
    print(f"{'LED':>5} {'meth':>5} {'D px':>5} {'hidden':>6} {'σ model x,y':>12} "
          f"{'RMS move x,y':>13} {'max x,y':>11} {'RMS/σ x,y':>11} {'RMS/floor':>11} "
          f"{'jpeg x,y':>10} {'crop x,y':>10} {'gain x,y':>10} {'flips':>5} {'hid±':>4} {'miss':>4}",
          file=f)
    for k, e in s["leds"].items():
        star = ["", ""]
        star[1 - e["readout_axis"]] = "*"

        def pair(v, fmt=".2f", star=star):
            return f"{v[0]:{fmt}}{star[0]},{v[1]:{fmt}}{star[1]}"

        fam = e["rms_move_px_by_family"]
        print(f"{k:>5} {e['centroid_method']:>5} {e['diameter_px']:5.0f} "
              f"{''.join('H' if h else '-' for h in e['readout_edges_hidden']):>6} "
              f"{pair(e['sigma_model_px']):>12} {pair(e['rms_move_px']):>13} "
              f"{pair(e['max_move_px'], '.1f'):>11} {pair(e['rms_over_sigma'], '.1f'):>11} "
              f"{pair(e['rms_over_floor'], '.1f'):>11} "
              + " ".join(f"{pair(fam[x], '.1f') if x in fam else '-':>10}"
                         for x in ("jpeg", "crop", "gain"))
              + f" {e['method_flips']:5d} {e['hidden_changes']:4d} {e['missing']:4d}", file=f)
    mm = 1e3
    print(f"  fix: RMS move {np.round(mm * np.array(s['fix_rms_move_m']), 2).tolist()} mm, max "
          f"{np.round(mm * np.array(s['fix_max_move_m']), 2).tolist()} mm; covariance σ "
          f"{np.round(mm * np.array(s['position_sigma_m']), 2).tolist()} mm; mean NEES "
          f"{s['fix_mean_nees'] if s['fix_mean_nees'] is None else round(s['fix_mean_nees'], 2)}",
          file=f)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 JPEG qualities, 4 crops, 2 gains")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    ap.add_argument("--photos", type=Path, default=REAL, help="folder of the rig's photos")
    ap.add_argument("--threshold-fraction", type=float, default=None,
                    help="detector's blob threshold fraction (default: the detector's)")
    ap.add_argument("--merge-gap-periods", type=float, default=None,
                    help="detector's merge gap in band periods of the lowest tag (default 1)")
    args = ap.parse_args(argv)
    paths = [args.photos / p for p in PHOTOS if (args.photos / p).is_file()]
    if not paths:
        print(f"centroid_stability: no photos in {args.photos}", file=sys.stderr)
        return 2
    leds = load_map(MAP)
    camera = get_preset("lumia1020")
    options = {}
    if args.threshold_fraction is not None:
        options["threshold_fraction"] = args.threshold_fraction
    if args.merge_gap_periods is not None:
        f_low = min(m.frequency_hz for m in leds)
        options["merge_gap_px"] = args.merge_gap_periods / (f_low * camera.row_time_s)
    plan = QUICK if args.quick else {"qualities": QUALITIES, "offsets": OFFSETS, "gains": GAINS}
    summaries = []
    for path in paths:
        summaries.append(summarise(path.name, measure(path, leds, camera, options=options,
                                                       plan=plan)))
        print_table(summaries[-1])
    fit = fit_floor(summaries)
    print(f"\nfloor fitted to {fit['stable']} stable LED axes (RMS move < {UNSTABLE_PX} px): "
          f"{fit['floor_px']:.3f} px ⊕ {fit['per_diameter']:.4f}·D (the model: {FLOOR_PX} px ⊕ "
          f"{FLOOR_PER_DIAMETER}·D); RMS move / model floor: median "
          f"{fit['ratio_median']:.2f}, 90th percentile {fit['ratio_p90']:.2f}; unstable: "
          f"{', '.join(fit['unstable']) or 'none'}", file=sys.stdout)
    if args.json:
        print_json({"photos": summaries, "detect_options": options,
                    "floor_px": FLOOR_PX, "floor_per_diameter": FLOOR_PER_DIAMETER, "fit": fit})
    return 0


if __name__ == "__main__":
    sys.exit(main())
