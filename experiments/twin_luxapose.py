"""The ``luxapose_rig`` twin against the real Luxapose photos, per LED (issue 10 "What it must show").

    python experiments/twin_luxapose.py [PHOTO …] [--quick] [--json] [--spp N] [--draws N] [--params k=v,…]

The pipeline (PnP pose of each photo, native-timing windows of the twin, ``vlcsim.compare`` and the
issue's criteria) is :mod:`vlcsim.report.twin`; this script runs it on the given photos of the rig
(Lumia 1020 JPEGs, full size, resized, cropped at the native pixel scale or rotated by 90°/180°,
each posed with the camera at its own pixels; one that cannot be posed is skipped in one line
with the reason and the run goes on to the summary; default: every JPEG in ``../shared/real/luxapose/``,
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

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.errors import ParameterError  # noqa: E402
from vlcsim.report.twin import DRAWS, resolve_photos, twin_photos  # noqa: E402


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
    try:
        paths = resolve_photos(args.photos, quick=args.quick)
    except ParameterError as err:
        print(f"twin_luxapose: error: {err}", file=sys.stderr)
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
    try:
        result = twin_photos(paths, params=params, spp=args.spp, draws=args.draws, seed=1)
    except ParameterError as err:  # e.g. an unknown scene parameter: nothing to go on with
        print(f"twin_luxapose: error: {err}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
