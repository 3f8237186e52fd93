"""The detector's limits on a benchmark population: curves and headline numbers, both decision rules.

    .venv/bin/python experiments/detector_limits.py [--dataset DIR | --rooms N --out DIR] [--json]

With ``--dataset`` the curves of :mod:`vlcsim.report.detector_limits` are measured on that
``vlcsim-population`` dataset; otherwise ``experiments/population_default.toml`` is built with
``--rooms`` rooms (default 112: 2016 frames) into ``--out``. Prints the curves' tables and the
headline (recall of tags with ≥ 2.5 periods and predicted SNR ≥ 14 dB, frequency error with ≥ 3
periods, false ids with the Wilson 95% upper bound of frames with one) per rule, writes
``detector_limits.png`` beside the dataset; with ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.io import print_json  # noqa: E402
from vlcsim.report.detector_limits import curves, headline, measure, plot  # noqa: E402

ROOT = Path(__file__).resolve().parent


def build(rooms: int, out: Path) -> Path:
    from vlcsim.population.config import load_population_config, population_config_from_dict
    from vlcsim.population.dataset import write_population

    config = load_population_config(ROOT / "population_default.toml")
    raw = json.loads(json.dumps(config.raw))
    raw["generator"] |= {"rooms": rooms, "name": "population_limits"}
    write_population(population_config_from_dict(raw), out, progress=True)
    return out


def _rate(w: dict) -> str:
    if not w["n"]:
        return "—"
    return f"{w['value']:.3f} [{w['low']:.3f}, {w['high']:.3f}] (n={w['n']})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", help="an existing vlcsim-population dataset")
    ap.add_argument("--rooms", type=int, default=112, help="rooms to build (default 112)")
    ap.add_argument("--out", default="datasets/population_limits",
                    help="where to build the dataset (without --dataset)")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    dataset = Path(args.dataset) if args.dataset else build(args.rooms, Path(args.out))
    measured = measure(dataset, progress=True)
    curve = curves(measured)
    head = headline(measured)
    rules = measured["rules"]
    for key in ("periods", "rows", "snr_db"):
        print(f"\ndetection probability against {key}")
        print(f"{'bin':>12} {'tags':>5} {'ideal':>6} " + " ".join(f"{r:>32}" for r in rules))
        for e in curve[f"detection_vs_{key}"]:
            span = f"{e['low']:g}–{e['high']:g}" if e["high"] is not None else f"≥{e['low']:g}"
            ideal = "—" if e["ideal"] is None else f"{e['ideal']:.3f}"
            print(f"{span:>12} {e['tags']:5d} {ideal:>6} "
                  + " ".join(f"{_rate(e[r]):>32}" for r in rules))
    print("\nrelative frequency error against periods (found square-wave tags)")
    for e in curve["frequency_error_vs_periods"]:
        span = f"{e['low']:g}–{e['high']:g}" if e["high"] is not None else f"≥{e['low']:g}"
        cells = []
        for r in rules:
            v = e[r]
            cells.append(f"{r}: n={v['found']} median {v['median'] or 0:.4f} p90 {v['p90'] or 0:.4f} "
                         f"CRB {v['crb_median'] or 0:.4f}")
        print(f"{span:>12} " + " | ".join(cells))
    print("\nfalse ids per frame against foreign objects in view")
    for e in curve["false_ids_vs_foreign_objects"]:
        print(f"{e['foreign_objects']:>4} ({e['frames']} frames) "
              + " ".join(f"{r}: {e[r]['value']:.3f} [{e[r]['low']:.3f}, {e[r]['high']:.3f}]"
                         for r in rules))
    print(f"\n{head['frames']} frames, {head['tags']} visible tags, {head['strong_tags']} with "
          "≥ 2.5 periods and ≥ 14 dB")
    for r in rules:
        h = head[r]
        fe = h["frequency_error"]
        print(f"{r:>5}: recall (strong) {_rate(h['recall_strong'])}; recall (all) "
              f"{_rate(h['recall_all'])}; frequency error ≥ 3 periods median {fe['median'] or 0:.4f} "
              f"p95 {fe['p95'] or 0:.4f} (≤ 0.5%: {fe['share_within_0.5%'] or 0:.3f}); false ids "
              f"{h['false_ids']}, frames with one {_rate(h['frames_with_false_id'])}")
        print(f"       false ids by kind {h['false_ids_by_kind']}; misidentifications (foreign + "
              f"wrong tag) {h['misidentifications']}, frames with one "
              f"{_rate(h['frames_with_misidentification'])}")
    figure = plot(curve, rules, dataset.parent / "detector_limits.png")
    print(f"figure: {figure}")
    if args.json:
        print_json({"dataset": str(dataset), "figure": str(figure), "headline": head,
                    "curves": curve})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
