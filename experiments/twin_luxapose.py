"""The ``luxapose_rig`` twin against the real Luxapose photos, per LED (issue 10 "What it must show").

    python experiments/twin_luxapose.py [PHOTO …] [--quick] [--json] [--spp N] [--draws N] [--params k=v,…]

The pipeline (PnP pose of each photo, native-timing windows of the twin, ``vlcsim.compare`` and the
issue's criteria) is :mod:`vlcsim.report.twin`; this script runs it on the given photos of the rig
(Lumia 1020 JPEGs, full size or resized; default: every JPEG in ``../shared/real/luxapose/``,
the two bundled ones first; ``--quick``: ``small_blob.jpg`` only) with chosen scene parameters
and prints, per LED, real vs sim and the criteria met. The twin's value is the median over
``--draws`` driver-jitter draws (default :data:`vlcsim.report.twin.DRAWS`; the draws' range in
brackets). With ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.errors import ParameterError  # noqa: E402
from vlcsim.report.twin import DRAWS, PHOTOS, REAL, TooFewLedsError, photos_in, twin_photo  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("photos", nargs="*", type=Path,
                        help="photos of the rig (default: every JPEG in the photos folder)")
    parser.add_argument("--quick", action="store_true", help="small_blob.jpg only")
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--draws", type=int, default=DRAWS, help="driver-jitter draws (median)")
    parser.add_argument("--params", default="", help="scene parameters k=v,… (e.g. led_beam_n=3)")
    args = parser.parse_args(argv)
    paths = args.photos or [REAL / n for n in (PHOTOS[:1] if args.quick else photos_in(REAL))]
    if not paths:
        print(f"twin_luxapose: error: photos folder={str(REAL)!r}: expected JPEGs of the rig there",
              file=sys.stderr)
        return 2
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        print(f"twin_luxapose: error: photos={missing}: expected existing photo files", file=sys.stderr)
        return 2
    try:
        params = dict(kv.split("=") for kv in args.params.split(",") if kv)
    except ValueError:
        params = None
    bad = (("--spp", args.spp, "an integer >= 1") if args.spp < 1 else
           ("--draws", args.draws, "an integer >= 1") if args.draws < 1 else
           ("--params", args.params, "k=v pairs separated by commas") if params is None else None)
    if bad:
        print(f"twin_luxapose: error: {bad[0]}={bad[1]!r}: expected {bad[2]}", file=sys.stderr)
        return 2
    result = {"photos": {}, "params": params, "spp": args.spp}
    met = total = 0
    for path in paths:
        name = path.name
        if name in result["photos"]:
            name = str(path)  # two photos of one name: the second under its path
        try:
            res = twin_photo(path.name, folder=path.parent, params=params, spp=args.spp, seed=1,
                             draws=args.draws)
        except TooFewLedsError as err:  # no pose for this photo: the others go on
            print(f"{name}: skipped: {err}")
            result["photos"][name] = {"error": str(err)}
            continue
        except ParameterError as err:  # e.g. an unknown scene parameter: nothing to go on with
            print(f"twin_luxapose: error: {err}", file=sys.stderr)
            return 2
        pose = res["pose"]
        print(f"{name}: camera at {np.round(pose[:3, 3], 3).tolist()} m, {len(res['detected'])} LEDs")
        for led_id, entry in res["leds"].items():
            x0, y0, w, h = entry["window"]
            print(f"  LED {led_id} Hz, window {w}×{h} at ({x0}, {y0}), render {entry['render_s']:.1f} s")
            for metric, e in entry.items():
                if isinstance(e, dict):
                    mark = "" if e["pass"] is None else ("  pass" if e["pass"] else "  MISS")
                    k, label = (1e6, metric[:-2] + "_us") if metric.endswith("_s") else (1, metric)
                    spread = (f"  [{k * np.nanmin(e['sim_draws']):.3f}, {k * np.nanmax(e['sim_draws']):.3f}]"
                              if np.isfinite(e.get("sim_draws", [np.nan])).any() else "")
                    print(f"    {label:<16} real {k * e['real']:9.3f}   sim {k * e['sim']:9.3f}"
                          f"{spread}{mark}")
            met += sum(1 for e in entry.values() if isinstance(e, dict) and e["pass"])
            total += sum(1 for e in entry.values() if isinstance(e, dict) and e["pass"] is not None)
        result["photos"][name] = {"pose": pose.tolist(), "leds": res["leds"]}
    print(f"criteria met: {met} of {total}")
    result["criteria_met"], result["criteria_total"] = met, total
    if args.json:
        print(json.dumps(result, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
