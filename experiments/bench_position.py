"""Benchmark: wall time of the 50 × 120 s one-LED EKF Monte Carlo (vectorized across trials),
against the same code with one trial (so the per-trial cost of vectorization shows).

    .venv/bin/python experiments/bench_position.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

from vlcsim.io import print_json
from vlcsim.positioning.montecarlo import MonteCarloConfig, run_monte_carlo


def _time(cfg: MonteCarloConfig, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_monte_carlo(cfg)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="50 × 20 s instead of 50 × 120 s")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    cfg = MonteCarloConfig(trials=50, duration_s=20.0 if args.quick else 120.0)
    full = _time(cfg, 1 if not args.quick else 2)
    single = _time(replace(cfg, trials=1), 2)
    ratio = full / (50 * single)
    print(f"CPU cores: {os.cpu_count()}")
    print(f"{'run':34s}{'seconds':>10s}")
    print(f"{f'50 trials × {cfg.duration_s:g} s (vectorized)':34s}{full:10.2f}")
    print(f"{f'1 trial × {cfg.duration_s:g} s':34s}{single:10.2f}")
    print(f"vectorized / (50 × single) = {ratio:.3f}  (target for 50 × 120 s: ≤ 30 s)")
    if args.json:
        print_json({"seconds": full, "single_trial_seconds": single,
                    "vectorized_over_looped_ratio": ratio, "trials": 50,
                    "duration_s": cfg.duration_s, "cpu_count": os.cpu_count()})


if __name__ == "__main__":
    main()
