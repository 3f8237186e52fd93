"""``vlcsim score DATASET PREDICTIONS.json``: recall, precision, false ids per frame, id accuracy
and centroid error of a detector's predictions on a ``vlcsim-population`` dataset, with 95%
intervals, overall and per stratum (:mod:`vlcsim.score`, ``docs/score.md``).

Predictions come from any detector in the ``vlcsim-predictions`` format, e.g. from
``vlcsim detect --dataset DATASET --out PREDICTIONS.json``. With ``--json`` the table goes to
stderr and stdout is the score as one JSON document.
"""

from __future__ import annotations

import sys

from vlcsim.commands import add_command


def register(sub) -> None:
    p = add_command(
        sub, "score", summary="score a detector's predictions on a benchmark dataset",
        description="Score a detector's predictions on a benchmark dataset: recall, precision, "
        "false ids per frame, id accuracy and centroid error, each with its 95% interval, "
        "overall and per stratum. Predictions may come from any detector in the "
        "vlcsim-predictions format, e.g. from 'vlcsim detect --dataset'.",
        examples=["vlcsim detect --dataset bench --out predictions.json",
                  "vlcsim score bench predictions.json --split test"])
    p.add_argument("dataset", help="vlcsim-population dataset folder (manifest.json, labels/)")
    p.add_argument("predictions", help="predictions file (vlcsim-predictions JSON, docs/score.md)")
    p.add_argument("--split", help="score only this split's images (e.g. test)")
    p.add_argument("--json", action="store_true",
                   help="print the score as one JSON document on stdout (the table goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from vlcsim.io import print_json
    from vlcsim.score import score

    result = score(args.dataset, args.predictions, split=args.split)
    print_table(result, file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print_json(result)
    return 0


def print_table(result: dict, *, file) -> None:
    """The score as a table: the overall metrics with their intervals, then each stratum's bins."""
    say = lambda *a: print(*a, file=file)  # noqa: E731
    split = f", split {result['split']}" if result.get("split") else ""
    say(f"{result['dataset']}{split}: {result['images']} images "
        f"({result['images_without_predictions']} without predictions), {result['tags']} tags, "
        f"{result['predictions']} predictions by {result.get('detector') or 'an unnamed detector'}; "
        f"{result['true_positives']} true positives, {result['false_ids']} false ids "
        f"(radius {result['matching']['radius_rule']}, {100 * result['matching']['confidence']:g}% "
        f"intervals)")
    for key, name in (("recall", "recall"), ("precision", "precision"),
                      ("false_ids_per_frame", "false ids/frame"), ("id_accuracy", "id accuracy")):
        say(f"  {name:<17} {_rate(result[key]):>22}  n={result[key]['n']}")
    e = result["centroid_error_px"]
    say(f"  {'centroid error':<17} " + ("-" if e["n"] == 0 else
        f"median {e['median']:.3f} px [{e['median_low']:.3f}, {e['median_high']:.3f}], "
        f"p90 {e['p90']:.3f} px") + f"  n={e['n']}")
    for stratum, bins in result["strata"].items():
        say(f"{stratum:<18} {'n':>6} {'images':>6} {'recall [low, high]':>22} {'id acc':>6} "
            f"{'false ids/frame':>15} {'median err px':>13}")
        for b in bins:
            ida, fid = b["id_accuracy"], b["false_ids_per_frame"]
            err = b["centroid_error_px"]["median"]
            say(f"  {b['bin']:<16} {b['n']:>6} {b['images']:>6} {_rate(b['recall']):>22} "
                f"{_value(ida):>6} {_value(fid):>15} {'-' if err is None else f'{err:.3f}':>13}")


def _rate(m: dict) -> str:
    if m["value"] is None:
        return "-"
    return f"{m['value']:.3f} [{m['low']:.3f}, {m['high']:.3f}]"


def _value(m: dict | None) -> str:
    return "-" if m is None or m["value"] is None else f"{m['value']:.3f}"
