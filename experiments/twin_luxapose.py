"""The ``luxapose_rig`` twin against the real Luxapose photos, per LED (issue 10 "What it must show").

    python experiments/twin_luxapose.py [--quick] [--json] [--spp N] [--params k=v,…]

The pipeline (PnP pose of each photo, native-timing windows of the twin, ``vlcsim.compare`` and the
issue's criteria) is :mod:`vlcsim.report.twin`; this script runs it on ``../shared/real/luxapose/``
(``--quick``: ``small_blob.jpg`` only) with chosen scene parameters and prints, per LED, real vs
sim. With ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.report.twin import PHOTOS, REAL, twin_photo  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small_blob.jpg only")
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--params", default="", help="scene parameters k=v,… (e.g. led_beam_n=3)")
    args = parser.parse_args(argv)
    if not REAL.is_dir():
        print(f"twin_luxapose: error: photos={REAL}: expected the Luxapose photos folder",
              file=sys.stderr)
        return 2
    params = dict(kv.split("=") for kv in args.params.split(",") if kv)
    result = {"photos": {}, "params": params, "spp": args.spp}
    for name in PHOTOS[:1] if args.quick else PHOTOS:
        res = twin_photo(name, params=params, spp=args.spp, seed=1)
        pose = res["pose"]
        print(f"{name}: camera at {np.round(pose[:3, 3], 3).tolist()} m, {len(res['detected'])} LEDs")
        for led_id, entry in res["leds"].items():
            x0, y0, w, h = entry["window"]
            print(f"  LED {led_id} Hz, window {w}×{h} at ({x0}, {y0}), render {entry['render_s']:.1f} s")
            for metric, e in entry.items():
                if isinstance(e, dict):
                    mark = "" if e["pass"] is None else ("  pass" if e["pass"] else "  MISS")
                    k, label = (1e6, metric[:-2] + "_us") if metric.endswith("_s") else (1, metric)
                    print(f"    {label:<16} real {k * e['real']:9.3f}   sim {k * e['sim']:9.3f}{mark}")
        result["photos"][name] = {"pose": pose.tolist(), "leds": res["leds"]}
    if args.json:
        print(json.dumps(result, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
