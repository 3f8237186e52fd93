"""Monte Carlo noise of the benchmark population's renders against spp: how far a lit wall in a
basis image is from the smooth surface a photo shows.

    .venv/bin/python experiments/render_noise.py [--rooms 0,1,2] [--spp 4,16,64] [--json]

For each room of ``experiments/population_default.toml`` (its first view), the basis images are
rendered at each spp and summed (every light at full level); the statistic is the median, over
the wall pixels (the 20th–70th percentile of brightness: not the LEDs, not black), of the
horizontal neighbour difference over √2 divided by the local mean — the relative pixel noise for
a smooth wall (a texture adds a floor that does not fall with spp). Monte Carlo noise falls as
1/√spp. Prints a table; with ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.io import print_json  # noqa: E402

ROOT = Path(__file__).resolve().parent


def wall_noise(total: np.ndarray) -> float:
    """Median relative neighbour difference over the frame's mid-bright pixels (see above)."""
    lum = np.asarray(total, np.float64).mean(axis=-1)
    diff = np.abs(np.diff(lum, axis=1)) / np.sqrt(2)
    mean = (lum[:, 1:] + lum[:, :-1]) / 2
    walls = (mean > 0) & (mean > np.percentile(mean, 20)) & (mean < np.percentile(mean, 70))
    return float(np.median(diff[walls] / mean[walls]))


def main(argv=None) -> int:
    from vlcsim.population.config import load_population_config
    from vlcsim.population.dataset import draw_room, draw_views, load_room
    from vlcsim.render import render_basis

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", default="0,1,2", help="room indices (default 0,1,2)")
    ap.add_argument("--spp", default="4,16,64", help="samples per pixel (default 4,16,64)")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    config = load_population_config(ROOT / "population_default.toml")
    rows = []
    print(f"{'room':>8} {'kind':>9} {'spp':>4} {'basis s':>8} {'wall noise':>10}", file=sys.stderr)
    for index in (int(v) for v in args.rooms.split(",")):
        room = draw_room(config, index)
        view = draw_views(config, room)[0]
        for spp in (int(v) for v in args.spp.split(",")):
            scene = load_room(room, view, spp=spp, max_depth=config.max_depth,
                              rectangles=config.rectangles)
            start = time.perf_counter()
            basis = render_basis(scene, seed=1, world_from_camera=np.asarray(view.world_from_camera))
            seconds = time.perf_counter() - start
            total = basis.ambient.astype(np.float64) + sum(basis.leds.values())
            rows.append({"room": room.name, "kind": room.kind, "spp": spp,
                         "basis_seconds": seconds, "wall_noise": wall_noise(total)})
            r = rows[-1]
            print(f"{r['room']:>8} {r['kind']:>9} {spp:4d} {seconds:8.2f} {r['wall_noise']:10.3f}",
                  file=sys.stderr)
    if args.json:
        print_json({"config": "experiments/population_default.toml", "rows": rows})
    else:
        print(json.dumps({"rows": len(rows)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
