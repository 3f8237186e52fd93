"""``vlcsim video SCENE --out DIR``: render a moving phone's rolling-shutter video with its IMU.

Motion: ``--trajectory T.csv`` (TUM or EuRoC body poses) or ``--walk loop|line`` (hand-held loop
around ``--centre``, or a back-and-forth line at ``--speed-m-s``); ``--config FILE.toml`` reads a
``[video]`` table instead. Writes frames, per-frame labels, ``imu.csv``, ``groundtruth.tum`` and a
versioned manifest (:mod:`vlcsim.video`); ``--image-format jpg`` saves (and detects on) the phone's JPEG
through ``--isp``. ``vlcsim video --validate DIR`` checks one (exit 1 on a
problem). With ``--json`` stdout is one JSON document and the human lines go to stderr.
"""

from __future__ import annotations

import functools
import json
import sys

from vlcsim.commands import add_command


def _centre(text: str) -> tuple:
    from vlcsim.errors import ParameterError

    try:
        c = tuple(float(v) for v in text.split(","))
    except ValueError:
        c = ()
    if len(c) != 2:
        raise ParameterError("--centre", text, "'x,y' in m")
    return c


def register(sub) -> None:
    p = add_command(
        sub, "video", summary="render a moving phone's video with IMU and ground truth",
        description="Render a rolling-shutter video of a phone moving through a scene (a "
        "trajectory file, or a simulated walk), with its IMU stream, per-frame labels and the "
        "ground-truth poses. With --validate, check a video folder instead (exit status 1 on a "
        "problem).",
        examples=["vlcsim video office --walk loop --frames 30 --fps 10 --out walk"])
    p.add_argument("scene", nargs="?", default="office")
    p.add_argument("--out", help="output folder")
    p.add_argument("--config", help="TOML file with a [video] table (replaces the options)")
    p.add_argument("--trajectory", help="TUM or EuRoC trajectory CSV (body poses)")
    p.add_argument("--walk", default="loop", help="loop or line (without --trajectory)")
    p.add_argument("--centre", default="2,2", help="walk centre 'x,y' in m")
    p.add_argument("--speed-m-s", type=float, default=1.0, help="line walk peak speed")
    p.add_argument("--fps", type=float, default=10.0)
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--width", type=int, default=160)
    p.add_argument("--height", type=int, default=120)
    p.add_argument("--spp", type=int, default=4)
    p.add_argument("--camera", default=None)
    p.add_argument("--radiance-scale", type=float, default=0.1)
    p.add_argument("--blur-samples", type=int, default=1,
                   help="camera poses per row's exposure, motion blur in one pass (1: none)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--exr", action="store_true", help="also write the linear radiance")
    p.add_argument("--image-format", default="png", help="png (the sensor's 8-bit image) or jpg "
                   "(the phone's JPEG through the ISP; the detector reads it)")
    p.add_argument("--isp", default=None, help="ISP preset for jpg (default: the camera's, else "
                   "neutral)")
    p.add_argument("--validate", metavar="DIR", help="validate the video in DIR and exit")
    p.add_argument("--overwrite", action="store_true", help="replace the vlcsim output in --out "
                   "(only the files its run recorded are removed)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from vlcsim.errors import ParameterError
    from vlcsim.io import print_json
    from vlcsim.video import VideoConfig, load_config, validate, write_video

    say = functools.partial(print, file=sys.stderr if args.json else sys.stdout)
    if args.validate:
        from vlcsim.commands.dataset import report_validation

        return report_validation(args.validate, validate, kind="video", say=say,
                                 as_json=args.json)
    if not args.out:
        raise ParameterError("--out", None, "an output folder")
    if args.config:
        config = load_config(args.config)
    else:
        config = VideoConfig(scene=args.scene, camera=args.camera, width=args.width,
                             height=args.height, spp=args.spp, fps=args.fps, frames=args.frames,
                             radiance_scale=args.radiance_scale, blur_samples=args.blur_samples,
                             walk=args.walk, walk_centre_m=_centre(args.centre),
                             walk_speed_m_s=args.speed_m_s, trajectory=args.trajectory,
                             seed=args.seed, exr=args.exr, image_format=args.image_format,
                             isp=args.isp)
    if config.trajectory is not None:
        config.motion()  # a bad trajectory file is refused before any rendering
    manifest = write_video(config, args.out, progress=not args.no_progress and not args.json,
                           overwrite=args.overwrite)
    detected = sum(len(json.loads((Path(args.out) / f).read_text())["detections"])
                   for f in manifest["files"] if f.startswith("labels/"))
    say(f"{args.out}: {manifest['frames']} frames, {detected} detections")
    if args.json:
        print_json({"video": args.out, "frames": manifest["frames"], "detections": detected})
    return 0

