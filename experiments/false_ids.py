"""False ids and tag detection rate among foreign lights (scene ``office_interference``, real photos).

The counting is :mod:`vlcsim.report.false_ids` (its docstring describes the scene, the PWM draws,
the matching and the intervals); this script runs it at a chosen size and on the real Luxapose
photos, and prints the table (``--json``: one JSON object last).

    .venv/bin/python experiments/false_ids.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.io import print_json  # noqa: E402
from vlcsim.report.false_ids import real, synthetic  # noqa: E402

REAL = Path(__file__).resolve().parents[2] / "shared" / "real" / "luxapose"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one pose, one exposure and ISO, 4 phases")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    ap.add_argument("--phases", type=int, default=56,
                    help="frames per pose, exposure and ISO (default 56: 1008 frames per plan)")
    args = ap.parse_args(argv)
    syn = synthetic(exposures=[1e-4] if args.quick else [5e-5, 1e-4, 2e-4],
                    iso_factors=[1.0] if args.quick else [1.0, 4.0],
                    phases=4 if args.quick else args.phases, spp=2 if args.quick else 4,
                    pose_count=1 if args.quick else 3)
    rl = real(REAL)
    print(f"{'plan':>30} {'safe':>5} {'frames':>6} {'false ids':>9} {'false-id frames 95%':>22} "
          f"{'tags ≥14 dB found':>18} {'rate 95%':>16}")
    for name, r in syn.items():
        lo, hi = r["false_id_frame_rate_ci95"]
        dlo, dhi = r["detection_rate_ci95"]
        found = f"{r['tags_found_snr_ge_14db']}/{r['tags_snr_ge_14db']}"
        print(f"{name[:30]:>30} {r['checker_safe']!s:>5} {r['frames']:6d} {r['false_ids']:9d} "
              f"{f'[{lo:.4f}, {hi:.4f}]':>22} {found:>18} {f'[{dlo:.4f}, {dhi:.4f}]':>16}")
    for name, r in rl.items():
        print(f"real {name}: expected {r['expected_hz']}, found {r['found_hz']}, "
              f"false ids {r['false_ids']}")
    if args.json:
        print_json({"synthetic": syn, "real": rl})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
