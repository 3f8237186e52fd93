"""``vlcsim locate IMAGE --camera P --map MAP.toml``: the camera's pose from one photo of mapped LEDs.

Detects the map's tags (:func:`vlcsim.detect.detect`, candidates = the map's frequencies; the
strongest detection of each id is used), then solves the pose
(:func:`vlcsim.positioning.locate.locate`): PnP with ≥ 3 LEDs, the gravity + heading search with
2, gravity + yaw + height with 1. Every pose that reprojects about equally well is reported,
each with the first-order covariance of its position for the centroids' σ, which each LED's
detection gives (:mod:`vlcsim.positioning.uncertainty`).
"""

from __future__ import annotations

import sys

from vlcsim.commands import add_command
from vlcsim.errors import ParameterError


def register(sub) -> None:
    p = add_command(
        sub, "locate", summary="locate a photo against a map of LEDs (detect → PnP → pose)",
        description="Find the camera's position and orientation from one photo of LEDs whose "
        "positions and frequencies are in a map: the LEDs are detected, then the pose is solved "
        "(PnP with three or more LEDs; with one or two, --gravity and the height or heading are "
        "needed). Every pose that explains the photo about equally well is printed, each with "
        "its position uncertainty.",
        examples=["vlcsim locate photo.jpg --camera lumia1020 --map leds.toml"])
    p.add_argument("image", help="PNG/JPEG/TIFF frame from a rolling-shutter camera")
    p.add_argument("--camera", required=True,
                   help="camera preset (see 'vlcsim cameras') or camera file (.toml, .json)")
    p.add_argument("--map", required=True, help="LED map (TOML: [[led]] id, frequency_hz, "
                   "position_m = [x, y, z], optional size_m)")
    p.add_argument("--gravity", metavar="GX,GY,GZ",
                   help="accelerometer reading in the camera frame (world up; any scale): orders "
                        "ambiguous solutions; needed with 1–2 LEDs")
    p.add_argument("--height-m", type=float, help="camera height (m; needed with 1 LED)")
    p.add_argument("--yaw-deg", type=float,
                   help="heading of the image's x axis from world x (degrees; needed with 1 LED)")
    p.add_argument("--crop-px", metavar="X0,Y0,W,H",
                   help="the image is this region of the camera's full frame (native row time)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object on stdout (the table goes to stderr)")
    p.set_defaults(func=run)


def parse_vector(text: str | None, name: str):
    """``"0,0,9.8"`` → ``[0.0, 0.0, 9.8]`` (None stays None); three finite numbers, not all
    zero (a direction: a zero reading has none)."""
    import math

    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(map(math.isfinite, values)) or not any(values):
        raise ParameterError(name, text, "three comma-separated finite numbers GX,GY,GZ, not all "
                             "zero")
    return values


def run(args) -> int:
    from vlcsim.camera import get_preset
    from vlcsim.commands.detect import parse_crop
    from vlcsim.io import print_json, read_image
    from vlcsim.positioning.locate import load_map, locate_photo

    camera = get_preset(args.camera)
    leds = load_map(args.map)
    gravity = parse_vector(args.gravity, "--gravity")
    crop = parse_crop(args.crop_px)
    image = read_image(args.image)
    photo = locate_photo(image, leds, camera, gravity=gravity, height_m=args.height_m,
                         yaw_deg=args.yaw_deg, crop_px=crop, name=str(args.image))
    result, best, used = photo.located, photo.detections, photo.camera
    positions = {m.led_id: m.position_m for m in leds}
    sigma = result.best.centroid_sigma_px
    table = sys.stderr if args.json else sys.stdout
    print(f"{args.image}: camera {camera.name} at {used.width}×{used.height}, "
          f"{photo.count} detection(s), {len(result.leds)} mapped LED(s) used, method "
          f"{result.method}; {len(result.solutions)} solution(s)", file=table)
    print(f"{'id':>6} {'freq Hz':>8} {'SNR dB':>7} {'centroid x,y px':>18} {'σ x,y px':>11} "
          f"{'method':>8}", file=table)
    for k in result.leds:
        d = best[k]
        print(f"{k:>6} {d.frequency_hz:8.1f} {d.snr_db:7.1f} "
              f"{f'{d.centroid_px[0]:.1f},{d.centroid_px[1]:.1f}':>18} "
              f"{f'{sigma[k][0]:.2f},{sigma[k][1]:.2f}':>11} {d.centroid_method:>8}", file=table)
    print(f"{'#':>3} {'x m':>8} {'y m':>8} {'z m':>8} {'RMS px':>8} {'σx mm':>7} {'σy mm':>7} "
          f"{'σz mm':>7}", file=table)
    for i, s in enumerate(result.solutions):
        x, y, z = s.position_m
        sx, sy, sz = 1e3 * s.position_sigma_m
        print(f"{i:3d} {x:8.4f} {y:8.4f} {z:8.4f} {s.reprojection_rms_px:8.3f} {sx:7.2f} "
              f"{sy:7.2f} {sz:7.2f}", file=table)
    if args.json:
        print_json({"image": str(args.image), "camera": camera.name, "map": str(args.map),
                    "method": result.method, **result.best.to_dict(),
                    "leds": [{"id": k, "frequency_hz": best[k].frequency_hz,
                              "snr_db": best[k].snr_db, "centroid_px": list(best[k].centroid_px),
                              "centroid_method": best[k].centroid_method,
                              "centroid_sigma_px": list(sigma[k]),
                              "position_m": list(positions[k])} for k in result.leds],
                    "solutions": [s.to_dict() for s in result.solutions]})
    return 0
