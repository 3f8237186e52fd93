"""EMVA 1288 photon transfer: recover gain, temporal dark noise, dark signal and saturation.

A thin wrapper of :func:`vlcsim.sensor.photon_transfer.evaluate` (the method and its conventions
are documented there): prints the configured and recovered values, and with ``--json`` the
result as one JSON object last.

Run: ``.venv/bin/python experiments/photon_transfer.py [--quick] [--json] [--camera iphone6]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.io import print_json  # noqa: E402
from vlcsim.sensor.photon_transfer import QUANTITIES, evaluate  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="64×64 pixels, 30 steps")
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    parser.add_argument("--camera", default="iphone6")
    parser.add_argument("--iso", type=float, default=None,
                        help="default: 2 × base ISO, higher if the dark noise is < 1 DN")
    parser.add_argument("--seed", type=int, default=1288)
    args = parser.parse_args(argv)
    size, steps = (64, 30) if args.quick else (256, 60)
    res = evaluate(camera_name=args.camera, iso=args.iso, size=size, steps=steps, seed=args.seed)
    print(f"EMVA 1288 photon transfer, {res['setup']['configured']}")
    print(f"{'quantity':24s} {'configured':>12s} {'recovered':>12s} {'error':>8s}")
    for q in (*QUANTITIES, "dark_current_e_per_s"):
        r = res[q]
        err = (f"{100 * r['rel_error']:7.2f}%" if r["rel_error"] is not None
               else f"{r['abs_error']:8.3g}")
        print(f"{q:24s} {r['configured']:12.5g} {r['recovered']:12.5g} {err}")
    if args.json:
        print_json(res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
