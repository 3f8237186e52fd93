"""``vlcsim position``: Monte Carlo of the LED + IMU EKF (thesis §4.6.3 setting by default).

``--source projected`` (default) projects the LEDs and adds Gaussian pixel noise;
``--source rendered`` renders ``--trials`` office videos of ``--duration-s`` at 10 fps
(160×120, ``--spp``), each run on its own loop, and filters the detector's centroids
(:func:`vlcsim.video.render_trials`, :class:`vlcsim.video.RenderedTrials`: pixel σ the measured
centroid RMS across and along the readout axis unless ``--pixel-sigma-px`` is given).
``--filter thesis|improved`` (default :data:`DEFAULT_FILTER`: the thesis filter for the projected
source, the improved one for rendered videos).

Every size and σ is checked before any work (the run's memory is bounded, see
:data:`vlcsim.positioning.montecarlo.MEMORY_LIMIT_BYTES`), and so is the ``--plots`` folder. With
``--json`` the report goes to stderr and stdout is one JSON object.
"""

from __future__ import annotations

from vlcsim.commands import add_command
from vlcsim.errors import ParameterError
from vlcsim.io import check_writable_folder

#: The filter each source runs by default: the thesis's on its own (projected) setting; on
#: rendered videos the thesis filter's position NEES was in its 95% band on 11% of steps
#: (4 trials × 20 s), the improved filter's on 94%.
DEFAULT_FILTER = {"projected": "thesis", "rendered": "improved"}


def _leds(text: str) -> tuple:
    try:
        leds = tuple(tuple(float(c) for c in item.split(",")) for item in text.split(";") if item)
    except ValueError:
        leds = ()
    if not leds or any(len(p) != 3 for p in leds):
        raise ParameterError("--leds", text, "'x,y,z;x,y,z;…' LED positions in m")
    return leds


def integer(text: str) -> float:
    """An integer option that may be written in scientific notation (``1e3``); range checked by
    the config."""
    return float(text)


def register(subparsers) -> None:
    """Add the ``position`` subcommand."""
    p = add_command(
        subparsers, "position", summary="EKF positioning Monte Carlo (one LED + IMU)",
        description="Monte Carlo of positioning with one LED and the phone's IMU (an extended "
        "Kalman filter): simulated walks, with the LED's image position either projected with "
        "pixel noise or detected in rendered videos; prints the position errors and the "
        "filter's consistency (NEES).",
        examples=["vlcsim position --trials 20 --duration-s 60 --plots plots"])
    p.add_argument("--trials", type=integer, default=50)
    p.add_argument("--duration-s", type=float, default=120.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--leds", default="0,0,2.8",
                   help="LED positions 'x,y,z;x,y,z' in m (the walk circles the first)")
    p.add_argument("--pixel-sigma-px", type=float, default=None,
                   help="pixel σ (projected: default 4; rendered: default the measured RMS "
                   "across/along the readout axis)")
    p.add_argument("--source", choices=("projected", "rendered"), default="projected")
    p.add_argument("--filter", default=None,
                   help="thesis or improved (default: thesis with --source projected, the "
                        "thesis's setting; improved with --source rendered, whose centroids the "
                        "thesis filter is not consistent with)")
    p.add_argument("--spp", type=int, default=2, help="samples per pixel (--source rendered)")
    p.add_argument("--camera", default="generic640")
    p.add_argument("--sigma-position0-m", type=float, default=0.1)
    p.add_argument("--sigma-angle0-rad", type=float, default=1e-3)
    p.add_argument("--plots", default=None, metavar="DIR",
                   help="write error/NEES PNGs into DIR (e.g. renders)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (the report goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the Monte Carlo and print the report (and JSON)."""
    import functools
    import sys

    from vlcsim.io import print_json
    from vlcsim.positioning.montecarlo import (
        MonteCarloConfig,
        format_report,
        plot_errors,
        run_monte_carlo,
    )

    sigma = 4.0 if args.pixel_sigma_px is None else args.pixel_sigma_px
    if args.filter is None:
        args.filter = DEFAULT_FILTER[args.source]
    cfg = MonteCarloConfig(trials=args.trials, duration_s=args.duration_s, seed=args.seed,
                           led_positions_m=_leds(args.leds), pixel_sigma_px=sigma,
                           camera=args.camera, sigma_position0_m=args.sigma_position0_m,
                           sigma_angle0_rad=args.sigma_angle0_rad, filter=args.filter)
    plots = check_writable_folder(args.plots, name="plots") if args.plots else None
    say = functools.partial(print, file=sys.stderr if args.json else sys.stdout)
    extra = {}
    if args.source == "rendered":
        result, extra = _rendered(args, cfg)
    else:
        result = run_monte_carlo(cfg)
    say(format_report(result))
    summary = dict(result.summary) | {"source": args.source} | extra
    if plots is not None:
        summary["plots"] = [str(p) for p in plot_errors(result, plots)]
        say("plots: " + ", ".join(summary["plots"]))
    if args.json:
        print_json(summary | {"config": result.config.to_dict()})
    return 0


def _rendered(args, cfg):
    """Render ``cfg.trials`` office videos, each its own loop, and filter their detections with
    the measured centroid σ across/along the readout axis (:class:`vlcsim.video.RenderedTrials`)."""
    from vlcsim.errors import check_int
    from vlcsim.render.limits import MAX_SPP
    from vlcsim.video import RenderedTrials, render_trials

    spp = check_int("spp", args.spp, 1, MAX_SPP)
    frames = max(1, int(round(cfg.duration_s * 10)))
    trials = RenderedTrials(render_trials(cfg.trials, frames=frames, spp=spp, seed=cfg.seed))
    sigma = args.pixel_sigma_px if args.pixel_sigma_px is not None else trials.pixel_sigma_px
    result = trials.evaluate(pixel_sigma_px=sigma, filter=cfg.filter, seed=cfg.seed,
                             sigma_position0_m=cfg.sigma_position0_m,
                             sigma_angle0_rad=cfg.sigma_angle0_rad)
    return result, {"centroid_errors": trials.centroid_errors, "filter_pixel_sigma_px": sigma}
