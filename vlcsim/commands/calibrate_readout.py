"""``vlcsim calibrate-readout IMAGES… --frequencies-hz F1,… --camera P [--out CAM.toml]``: τ_row
from photos of known tags (thesis §3.1, Fig. 3.2), written into a camera file.

Each image shows one tag (on a lit wall, ``--roi frame``, or in view, ``--roi blobs``: the largest
blob) at its frequency. The DTFT peak of each row profile is fitted against the frequencies
(:func:`vlcsim.detect.calibration.calibrate_row_time`); the slope is τ_row of the images' rows,
scaled back to the camera's full-resolution rows (a binned image's rows are fewer; a crop's are
native). ``--out`` writes the camera (preset or file) with the measured τ_row, atomically.
"""

from __future__ import annotations

import sys

from vlcsim.commands import add_command
from vlcsim.errors import ParameterError


def register(sub) -> None:
    p = add_command(
        sub, "calibrate-readout",
        summary="measure the row time τ_row from photos of tags at known frequencies",
        description="Measure a camera's row readout time (τ_row) from photos of LED tags "
        "flickering at known frequencies, one photo per frequency: the band spacing in each "
        "photo is fitted against the frequencies. Optionally writes a camera file with the "
        "measured τ_row.",
        examples=["vlcsim calibrate-readout tag_1k.png tag_2k.png tag_3k.png "
                  "--frequencies-hz 1000,2000,3000 --camera iphone6"])
    p.add_argument("images", nargs="+", help="one photo per frequency (PNG/JPEG/TIFF)")
    p.add_argument("--frequencies-hz", required=True,
                   help="comma-separated tag frequency of each image, in order (Hz)")
    p.add_argument("--camera", required=True,
                   help="camera preset or camera file (.toml, .json) the photos were taken with")
    p.add_argument("--roi", default="frame", choices=("frame", "blobs"),
                   help="frame: a wall lit by the tag; blobs: the largest LED blob")
    p.add_argument("--crop-px", metavar="X0,Y0,W,H",
                   help="the images are this region of the camera's full frame")
    p.add_argument("--out", help="write the camera with the measured τ_row here (.toml, .json)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object on stdout (the table goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace
    from pathlib import Path

    import numpy as np

    from vlcsim.camera import camera_file_suffix, get_preset
    from vlcsim.commands.detect import parse_crop, parse_frequencies
    from vlcsim.detect import resolve_camera
    from vlcsim.detect.background import profile, to_gray
    from vlcsim.detect.blobs import find_blobs
    from vlcsim.detect.calibration import calibrate_row_time
    from vlcsim.io import print_json, read_image

    camera = get_preset(args.camera)
    freqs = parse_frequencies(args.frequencies_hz)
    if len(freqs) != len(args.images):
        raise ParameterError("--frequencies-hz", args.frequencies_hz,
                             f"one frequency per image ({len(args.images)})")
    seen = {}
    for path in args.images:
        key = Path(path).resolve()
        if key in seen:
            raise ParameterError("images", path, "a different photo for each frequency (image "
                                 f"{len(seen) + 1} is the file of image {seen[key] + 1})")
        seen[key] = len(seen)
    crop = parse_crop(args.crop_px)
    if args.out is not None:
        camera_file_suffix(Path(args.out))  # a bad name is refused before any work
    profiles, shape, used = [], None, None
    for path in args.images:
        gray = to_gray(read_image(path))
        if shape is not None and gray.shape != shape:
            raise ParameterError("images", path, f"the size of the first image ({shape[1]}×{shape[0]})")
        shape = gray.shape
        used, axis = resolve_camera(gray.shape, camera, gray=gray, crop_px=crop)
        region = gray
        if args.roi == "blobs":
            # The tag's period is what is being measured: band-split parts are merged across
            # gaps up to a tenth of the frame (detect()'s largest merge gap).
            blobs = find_blobs(gray, readout_axis=axis, merge_gap_px=0.1 * gray.shape[axis])
            if not blobs:
                raise ParameterError("images", path, "a photo with a bright LED blob (--roi blobs)")
            # Its middle third across the readout axis: the rows there are lit over nearly the
            # whole extent, so the disc's outline adds little to the profile.
            x0, y0, x1, y1 = max(blobs, key=lambda b: b.area_px).bbox_px
            if axis == 0:
                x0, x1 = x0 + (x1 - x0) // 3, x1 - (x1 - x0) // 3
            else:
                y0, y1 = y0 + (y1 - y0) // 3, y1 - (y1 - y0) // 3
            region = gray[y0:y1, x0:x1]
        profiles.append(profile(region, readout_axis=axis))
    fit = calibrate_row_time(profiles, freqs)
    native = fit.row_time_s * (1.0 if crop is not None else used.height / camera.height)
    table = sys.stderr if args.json else sys.stdout
    print(f"{len(profiles)} image(s) at {shape[1]}×{shape[0]}, camera {camera.name}: τ_row "
          f"{fit.row_time_s * 1e6:.4f} ± {fit.stderr_s * 1e6:.4f} µs per image row, "
          f"{native * 1e6:.4f} µs native (preset {camera.row_time_s * 1e6:.4f} µs), "
          f"r = {fit.r_value:.6f}", file=table)
    print(f"{'freq Hz':>9} {'peak cycles/row':>16} {'residual':>10}", file=table)
    resid = np.asarray(fit.peak_cycles_per_row) - (fit.intercept_cycles
                                                   + fit.row_time_s * np.asarray(freqs))
    for f, nu, r in zip(freqs, fit.peak_cycles_per_row, resid, strict=True):
        print(f"{f:9.1f} {nu:16.6f} {r:10.2e}", file=table)
    if args.out is not None:
        replace(camera, row_time_s=native).to_file(args.out)
        print(f"wrote {args.out}", file=table)
    if args.json:
        print_json({"camera": camera.name, "images": list(map(str, args.images)),
                    "frequencies_hz": freqs, "row_time_s": native,
                    "image_row_time_s": fit.row_time_s,
                    "stderr_s": fit.stderr_s * native / fit.row_time_s,
                    "r_value": fit.r_value, "preset_row_time_s": camera.row_time_s,
                    "peak_cycles_per_row": list(fit.peak_cycles_per_row), "out": args.out})
    return 0
