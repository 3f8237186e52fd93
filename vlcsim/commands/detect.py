"""``vlcsim detect IMAGE --camera PRESET``: LED ids, frequencies, SNR and centroids in one frame.

The readout axis is found from the image (a portrait photo of a landscape sensor has its rows
along image x). An image of another size than the sensor is the whole field of view binned to
that size (τ_row scaled); a crop of the full frame must say so with ``--crop-px`` (native τ_row).

``vlcsim detect --dataset DIR --out PRED.json [--detector vlcsim|luxapose]`` runs a detector on
every image of a ``vlcsim-population`` dataset instead, each with the camera, tag plan and
readout axis of its labels, and writes the predictions (``vlcsim-predictions``, ``docs/score.md``)
for ``vlcsim score``.
"""

from __future__ import annotations

import sys

from vlcsim.commands import add_command
from vlcsim.errors import ParameterError

#: Defaults of the single-image options that have one (``--dataset`` refuses other values).
METHOD, WINDOW, ROI = "dtft", "hann", "blobs"

#: Single-image options that ``--dataset`` takes from each image's labels or does not use.
SINGLE_IMAGE_OPTIONS = ("camera", "candidates_hz", "crop_px", "background", "background_method",
                        "align", "exposure_s", "width", "samples", "foreign_hz")


def register(sub) -> None:
    from vlcsim.detect import DECISIONS, ROIS
    from vlcsim.detect.background import BACKGROUND_METHODS
    from vlcsim.detect.spectrum import SNR_THRESHOLD_DB, SPECTRUM_METHODS, WINDOWS
    from vlcsim.detect.tone import FALSE_ALARM
    from vlcsim.score import DETECTORS

    p = add_command(
        sub, "detect", summary="detect LED ids (tag frequencies) and centroids in an image "
        "(or every image of a dataset)",
        description="Find the LEDs in a rolling-shutter photo and identify each by the frequency "
        "of its bands: id, frequency, SNR and centroid per LED. An image smaller than the "
        "camera's sensor is taken as the whole view, scaled down; a crop must say so with "
        "--crop-px. With --dataset, run a detector on every image of a benchmark dataset and "
        "write its predictions for 'vlcsim score'; with --check-plan, check a set of tag "
        "frequencies for a camera instead.",
        examples=["vlcsim detect office.png --camera iphone6 --candidates-hz 600,900,1200,1500",
                  "vlcsim detect --dataset bench --out predictions.json"])
    p.add_argument("image", nargs="?", help="PNG/JPEG/TIFF frame from a rolling-shutter camera "
                   "(not with --check-plan or --dataset)")
    p.add_argument("--camera",
                   help="camera preset (see 'vlcsim cameras') or camera file (.toml, .json); "
                        "required with IMAGE and --check-plan")
    p.add_argument("--candidates-hz", help="comma-separated tag frequencies F1,F2,… (Hz); "
                   "without it the strongest peak per blob is estimated")
    p.add_argument("--crop-px", metavar="X0,Y0,W,H",
                   help="the image is this region of the camera's full frame (native row time); "
                        "without it an image smaller than the sensor is taken as binned")
    p.add_argument("--background", help="background frame (long exposure, no bands)")
    p.add_argument("--background-method", choices=sorted(BACKGROUND_METHODS),
                   help="default: division with --background, none without")
    p.add_argument("--align", choices=("translation", "euclidean", "affine", "homography"),
                   help="align the background onto the frame (OpenCV ECC) first")
    p.add_argument("--method", default=METHOD, choices=sorted(SPECTRUM_METHODS))
    p.add_argument("--window", default=WINDOW, choices=sorted(WINDOWS))
    p.add_argument("--decision", default="cfar", choices=DECISIONS,
                   help="cfar: least-squares F test at a stated false-alarm rate, with sub-bin "
                        "frequency and consistency checks (default); snr: the thesis's rule at "
                        "--snr-threshold-db")
    p.add_argument("--false-alarm", type=float, default=FALSE_ALARM,
                   help=f"with cfar: expected false ids per unmodulated blob (default {FALSE_ALARM:g})")
    p.add_argument("--snr-threshold-db", type=float, default=SNR_THRESHOLD_DB,
                   help="with --decision snr: the decision level (dB, Eq. 3.6)")
    p.add_argument("--roi", default=ROI, choices=ROIS,
                   help="blobs: visible LEDs; frame: tags seen on a lit surface")
    p.add_argument("--check-plan", action="store_true",
                   help="check the --candidates-hz plan for the camera instead (main lobes, "
                        "row-folded harmonics)")
    p.add_argument("--exposure-s", type=float, help="with --check-plan: exposure (s)")
    p.add_argument("--width", type=int,
                   help="with --check-plan: the image width the camera is binned to (px)")
    p.add_argument("--samples", type=int,
                   help="with --check-plan: rows of the smallest blob (default the frame's)")
    p.add_argument("--foreign-hz", help="with --check-plan: foreign lines F1,F2,… (e.g. 100)")
    p.add_argument("--dataset", metavar="DIR",
                   help="detect every image of this vlcsim-population dataset (camera, tag plan "
                        "and readout axis from its labels) and write predictions to --out")
    p.add_argument("--out", metavar="PRED.json",
                   help="with --dataset: the predictions file to write (vlcsim-predictions)")
    p.add_argument("--detector", choices=sorted(DETECTORS),
                   help="with --dataset: the detector (default vlcsim)")
    p.add_argument("--no-progress", action="store_true", help="with --dataset: no progress bar")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object on stdout (the table goes to stderr)")
    p.set_defaults(func=run)


def check_plan_command(args) -> int:
    """``--check-plan``: which candidates the camera cannot tell apart."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.plans import check_plan
    from vlcsim.io import print_json

    if args.image is not None:
        raise ParameterError("image", args.image, "no image with --check-plan")
    if args.camera is None:
        raise ParameterError("--camera", None, "a camera preset or camera file with --check-plan")
    if args.candidates_hz is None:
        raise ParameterError("--candidates-hz", None, "a plan to check with --check-plan")
    camera = get_preset(args.camera)
    if args.width is not None:
        camera = camera.scaled(args.width)
    foreign = parse_frequencies(args.foreign_hz) if args.foreign_hz else ()
    check = check_plan(camera, parse_frequencies(args.candidates_hz), exposure_s=args.exposure_s,
                       window=args.window, samples=args.samples, foreign_hz=foreign)
    table = sys.stderr if args.json else sys.stdout
    print(f"plan {args.candidates_hz} Hz on camera {camera.name} ({camera.width}×{camera.height}, "
          f"row time {check.row_time_s * 1e6:.3f} µs, Nyquist {check.nyquist_hz:.0f} Hz), "
          f"{check.samples}-row profiles, {check.window} main lobe {check.spacing_hz:.0f} Hz: "
          f"{'safe' if check.safe else f'{len(check.conflicts)} conflict(s)'}", file=table)
    for c in check.conflicts:
        print(f"  {c.describe()}", file=table)
    if args.json:
        print_json(check.to_dict())
    return 0


def parse_frequencies(text: str | None):
    """``"2000,2500"`` → ``[2000.0, 2500.0]`` (None stays None)."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values:
        raise ParameterError("--candidates-hz", text, "comma-separated frequencies in Hz")
    return values


def parse_crop(text: str | None):
    """``"0,100,640,480"`` → ``(0, 100, 640, 480)`` (None stays None)."""
    if text is None:
        return None
    parts = text.split(",")
    if len(parts) != 4 or not all(p.strip().isdigit() for p in parts):
        raise ParameterError("--crop-px", text, "four integers X0,Y0,WIDTH,HEIGHT (pixels)")
    return tuple(int(p) for p in parts)


def dataset_command(args) -> int:
    """``--dataset DIR --out PRED.json``: a detector on every image of a dataset."""
    from pathlib import Path

    from vlcsim.detect.spectrum import SNR_THRESHOLD_DB
    from vlcsim.io import check_writable_folder, print_json
    from vlcsim.score import predict_dataset, write_json

    if args.image is not None:
        raise ParameterError("image", args.image, "no IMAGE with --dataset (the dataset's images "
                             "are detected)")
    if args.check_plan:
        raise ParameterError("--check-plan", True, "no --check-plan with --dataset")
    for name in SINGLE_IMAGE_OPTIONS:
        if getattr(args, name) is not None:
            raise ParameterError(f"--{name.replace('_', '-')}", getattr(args, name),
                                 "no value with --dataset (each image's labels give the camera "
                                 "and tag plan; the detector uses its defaults)")
    from vlcsim.detect.tone import FALSE_ALARM

    for name, default in (("method", METHOD), ("window", WINDOW), ("roi", ROI),
                          ("snr_threshold_db", SNR_THRESHOLD_DB), ("decision", "cfar"),
                          ("false_alarm", FALSE_ALARM)):
        if getattr(args, name) != default:
            raise ParameterError(f"--{name.replace('_', '-')}", getattr(args, name),
                                 f"the default {default!r} with --dataset (--detector "
                                 "vlcsim-snr runs the thesis's rule)")
    if args.out is None:
        raise ParameterError("--out", None, "a predictions file (.json) to write with --dataset")
    out = Path(args.out)
    if out.is_dir():
        raise ParameterError("--out", str(out), "a file path, not a folder")
    check_writable_folder(out.parent, name="--out")
    detector = args.detector or "vlcsim"
    predictions = predict_dataset(args.dataset, detector=detector,
                                  progress=not args.no_progress)
    write_json(out, predictions)
    images = predictions["images"]
    detections = sum(len(e["detections"]) for e in images)
    table = sys.stderr if args.json else sys.stdout
    refused = [e for e in images if "error" in e]
    for e in refused[:10]:
        print(f"  {e['image']}: {e['error']}", file=table)
    if len(refused) > 10:
        print(f"  … and {len(refused) - 10} more", file=table)
    print(f"{out}: {detections} detection(s) in {len(images)} image(s) of {args.dataset} by "
          f"{detector}; {predictions['errors']} image(s) refused by the detector", file=table)
    if args.json:
        print_json({"predictions": str(out), "images": len(images), "detections": detections,
                    "detector": detector, "errors": predictions["errors"]})
    return 0


def run(args) -> int:
    if args.dataset is not None:
        return dataset_command(args)
    for name in ("out", "detector"):
        if getattr(args, name) is not None:
            raise ParameterError(f"--{name}", getattr(args, name), "a value only with --dataset")
    if args.check_plan:
        return check_plan_command(args)
    if args.image is None:
        raise ParameterError("image", None, "an image (or --check-plan, or --dataset DIR)")
    if args.camera is None:
        raise ParameterError("--camera", None, "a camera preset or camera file for IMAGE "
                             "(see 'vlcsim cameras')")
    from vlcsim.camera import get_preset
    from vlcsim.detect import background_method_for, detect, resolve_camera
    from vlcsim.detect.background import to_gray
    from vlcsim.io import print_json, read_image

    camera = get_preset(args.camera)
    candidates = parse_frequencies(args.candidates_hz)
    crop = parse_crop(args.crop_px)
    removal = background_method_for(args.background_method, args.background is not None)
    image = read_image(args.image)
    background = None if args.background is None else read_image(args.background,
                                                                 name="--background")
    detections = detect(image, camera=camera, candidates_hz=candidates, background=background,
                        background_method=removal, method=args.method, window=args.window,
                        snr_threshold_db=args.snr_threshold_db, roi=args.roi,
                        align=args.align, crop_px=crop, decision=args.decision,
                        false_alarm=args.false_alarm)
    used, axis = resolve_camera(image.shape, camera, gray=to_gray(image), crop_px=crop)
    geometry = ("cropped" if crop is not None else
                "native" if (used.width, used.height) == (camera.width, camera.height) else "binned")
    table = sys.stderr if args.json else sys.stdout
    print(f"{args.image}: {image.shape[1]}×{image.shape[0]}, camera {camera.name} {geometry} at "
          f"{used.width}×{used.height} (row time {used.row_time_s * 1e6:.3f} µs), rows along "
          f"image {'y' if axis == 0 else 'x'}, background removal {removal}; "
          f"{len(detections)} detection(s)", file=table)
    print(f"{'id':>4} {'freq Hz':>9} {'peak Hz':>9} {'SNR dB':>7} {'p-value':>9} "
          f"{'centroid x,y px':>18} {'bbox x0,y0,x1,y1':>24} {'rows':>5}", file=table)
    for d in detections:
        cx, cy = d.centroid_px
        p = "-" if d.p_value is None else f"{d.p_value:.1e}"
        print(f"{'-' if d.led_id is None else d.led_id!s:>4} {d.frequency_hz:9.1f} "
              f"{d.peak_frequency_hz:9.1f} {d.snr_db:7.1f} {p:>9} {f'{cx:.1f},{cy:.1f}':>18} "
              f"{','.join(map(str, d.bbox_px)):>24} {d.samples:5d}", file=table)
    if args.json:
        print_json({"image": str(args.image), "camera": camera.name, "geometry": geometry,
                    "crop_px": None if crop is None else list(crop),
                    "width": used.width, "height": used.height, "row_time_s": used.row_time_s,
                    "readout_axis": axis, "background_method": removal,
                    "detections": [d.to_dict() for d in detections]})
    return 0
