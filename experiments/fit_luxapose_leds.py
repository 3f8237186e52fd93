"""Fit the ``luxapose_rig`` twin's domes to the real photos, in sample and cross-validated.

    python experiments/fit_luxapose_leds.py [--cross-validate] [--draws N] [--spp N] [--refine N]
                                            [--per-led-radius] [--no-cut] [--json]

The fit is ``vlcsim fit-twin``'s (:mod:`vlcsim.twin`): each photo of ``../shared/real/luxapose``
posed against ``experiments/luxapose_rig_map.toml`` with the lumia1020 at the EXIF 60 µs (its
camera model integrates two rows, 42.07 µs), the domes' radius, core, skirt, beam exponent and
per-LED intensities fitted to the photos' bright bands (a per-LED offset about the common level,
held to the alike LEDs' spread; an LED no fitted photo shows gets the common level), each tag's
oscillator offset from the fitted photos' measured frequencies (``led_<id>_frequency_error``), one
bias-correction step through the twin's own renders, the values put into the bundled
``luxapose_rig`` scene (its driver jitter and the rest kept). Then the twin is rendered at each
photo's pose and judged per LED by the issue's criteria (median of ``--draws`` driver-jitter
draws).

- **in sample**: fitted on both photos, scored on both;
- **cross-validated** (``--cross-validate``): fitted on one photo, scored on the other, and the
  reverse; the reported figure is the sum over the two folds.

Prints the fitted parameters (the ``<default>`` lines of ``luxapose_rig.xml``) and the criteria
met; with ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.errors import ParameterError  # noqa: E402
from vlcsim.positioning.locate import load_map  # noqa: E402
from vlcsim.report import twin as report_twin  # noqa: E402
from vlcsim.twin import cross_validation, fit_and_score, pose_photo  # noqa: E402

MAP = Path(__file__).resolve().parent / "luxapose_rig_map.toml"


def run(*, cross_validate: bool, draws: int, spp: int, refine: int, shared_radius: bool = True,
        disc_cut: bool = True, folder=None, say=print) -> dict:
    """``{"in_sample", "cross_validated": {"folds", "criteria_met", "criteria_total"}}`` (the
    latter with ``cross_validate``) on the bundled photos in ``folder``
    (:func:`vlcsim.twin.cross_validation`)."""
    folder = Path(folder or report_twin.photos_folder() or report_twin.REAL)
    camera = get_preset("lumia1020")
    leds = load_map(MAP)
    candidates = {m.led_id: m.frequency_hz for m in leds}
    posed = [pose_photo(folder / name, camera, leds, candidates) for name in report_twin.PHOTOS]
    options = {"leds": leds, "camera": camera, "base": "luxapose_rig",
               "exposure_s": report_twin.REQUESTED_EXPOSURE_S, "iso": report_twin.ISO,
               "refine": refine, "spp": spp, "draws": draws, "shared_radius": shared_radius,
               "disc_cut": disc_cut, "say": say}
    if not cross_validate:
        out = {"in_sample": fit_and_score(posed, posed, **options)}
    else:
        cv = cross_validation(posed, **options)
        out = {"in_sample": cv.pop("in_sample"), "cross_validated": cv}
        for f in cv["folds"]:
            say(f"fit on {', '.join(f['train'])}, scored on {', '.join(f['test'])}: "
                f"{f['criteria_met']} of {f['criteria_total']}")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cross-validate", action="store_true",
                        help="also fit on each photo and score on the other")
    parser.add_argument("--draws", type=int, default=report_twin.DRAWS,
                        help="driver-jitter draws (median) of the scores")
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--refine", type=int, default=2, help="bias-correction steps (0–5)")
    parser.add_argument("--per-led-radius", action="store_true", help="a radius per LED")
    parser.add_argument("--no-cut", action="store_true",
                        help="no disc edge in the fit (the radius where the skirt reaches 0.3 %%)")
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    args = parser.parse_args(argv)
    folder = report_twin.photos_folder()
    if folder is None or not all((folder / n).is_file() for n in report_twin.PHOTOS):
        print(f"fit_luxapose_leds: error: photos={folder or report_twin.REAL}: expected the "
              f"Luxapose photos folder ({', '.join(report_twin.PHOTOS)})", file=sys.stderr)
        return 2
    try:
        result = run(cross_validate=args.cross_validate, draws=args.draws, spp=args.spp,
                     refine=args.refine, shared_radius=not args.per_led_radius,
                     disc_cut=not args.no_cut, folder=folder,
                     say=lambda t: print(t, file=sys.stderr, flush=True))
    except ParameterError as err:
        print(f"fit_luxapose_leds: error: {err}", file=sys.stderr)
        return 2
    for k, v in result["in_sample"]["fit"]["params"].items():
        print(f"    <default name=\"{k}\" value=\"{v}\"/>")
    for led, v in sorted(result["in_sample"]["frequency"].items()):
        print(f"LED {led}: oscillator offset {1e2 * v['frequency_error']:+.3f} ± {1e2 * v['sigma']:.3f} % "
              f"({v['views']} views)")
    print(f"criteria met in sample: {result['in_sample']['criteria_met']} of "
          f"{result['in_sample']['criteria_total']}")
    if "cross_validated" in result:
        cv = result["cross_validated"]
        print(f"criteria met cross-validated: {cv['criteria_met']} of {cv['criteria_total']}")
    if args.json:
        print(json.dumps(result, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
