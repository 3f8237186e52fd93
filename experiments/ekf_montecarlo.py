"""Thesis §4.6.3: one LED + IMU EKF, 50 Monte Carlo trials × 120 s, σ = 4 px, 10 fps, 100 Hz,
BMI160 noise. Reports max position/orientation error against the thesis (0.1941 m, 0.0018 rad),
NEES consistency (and the same for a filter told 3× or ⅓× the IMU noise, which must fail it),
and — to show the unobservable yaw about the vertical through a single LED —
the same run with a 3×3 LED grid (yaw σ then shrinks; with one LED it cannot).

    .venv/bin/python experiments/ekf_montecarlo.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from vlcsim.io import print_json
from vlcsim.positioning.montecarlo import (
    MonteCarloConfig,
    format_report,
    plot_errors,
    run_monte_carlo,
)

GRID = tuple((x, y, 2.8) for x in (-1.2, 0.0, 1.2) for y in (-1.2, 0.0, 1.2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 trials × 30 s")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--out-dir", default="renders")
    args = parser.parse_args()
    base = MonteCarloConfig()
    if args.quick:
        base = replace(base, trials=10, duration_s=30.0, blocked_s=((12.0, 15.0),))
    t0 = time.perf_counter()
    one = run_monte_carlo(base)
    seconds = time.perf_counter() - t0
    print("=== one LED (thesis setting) ===")
    print(format_report(one))
    plots = plot_errors(one, args.out_dir)
    print("plots: " + ", ".join(map(str, plots)))
    grid = run_monte_carlo(replace(base, led_positions_m=GRID))
    g, s = grid.summary, one.summary
    print("\n=== 3×3 LED grid (1.2 m pitch), same walk ===")
    print(f"{'':28s}{'one LED':>12s}{'grid':>12s}")
    for key in ("frames_with_led_fraction", "rmse_position_m", "max_position_error_after_10s_m",
                "max_orientation_error_rad", "final_yaw_sigma_rad", "final_roll_pitch_sigma_rad",
                "nees_position_in_band_fraction", "nees_orientation_in_band_fraction"):
        print(f"{key:28s}{s[key]:12.4g}{g[key]:12.4g}")
    print("\n=== filter told k × the IMU noise densities (NEES in the 95% band, % of steps) ===")
    mistuned = {}
    for k in (1 / 3, 3.0):
        n = base.noise
        told = replace(n, accel_density_m_s2_rt_hz=k * n.accel_density_m_s2_rt_hz,
                       gyro_density_rad_s_rt_hz=k * n.gyro_density_rad_s_rt_hz)
        m = run_monte_carlo(replace(base, filter_noise=told)).summary
        mistuned[f"{k:.3g}"] = m
        print(f"  k = {k:.3g}: position NEES mean {m['nees_position_mean']:.2f} "
              f"({100 * m['nees_position_in_band_fraction']:.1f}%), orientation "
              f"{m['nees_orientation_mean']:.2f} ({100 * m['nees_orientation_in_band_fraction']:.1f}%)")
    consistent = s["nees_position_in_band_fraction"] >= 0.9
    print(f"\nposition NEES in band on ≥ 90% of steps: {'yes' if consistent else 'NO'} "
          f"({100 * s['nees_position_in_band_fraction']:.1f}%); orientation: "
          f"{100 * s['nees_orientation_in_band_fraction']:.1f}%; run took {seconds:.1f} s")
    if args.json:
        print_json({"one_led": s, "grid": g, "mistuned": mistuned, "seconds": seconds,
                    "thesis": {"max_position_error_m": 0.1941, "max_orientation_error_rad": 0.0018},
                    "plots": [str(p) for p in plots], "config": base.to_dict()})


if __name__ == "__main__":
    main()
