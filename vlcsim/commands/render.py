"""``vlcsim render SCENE --out FILE.exr|FILE.png``: render one rolling-shutter frame.

EXR keeps the linear radiance (float32, metadata in the header); PNG runs the camera sensor model
(``--camera``, ``--iso``) and writes the camera's 8-bit output. A PNG preview accompanies an EXR.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from vlcsim.commands import add_command
from vlcsim.errors import ParameterError

#: ``--flag`` of each waveform override (``Waveform.overrides`` names).
OVERRIDE_FLAGS = {"frequency_hz": "--frequency-hz", "duty": "--duty", "bits": "--bits",
                  "symbol_rate_hz": "--symbol-rate-hz"}


def register(sub) -> None:
    from vlcsim.waveforms import cli_kinds

    p = add_command(
        sub, "render", summary="render a rolling-shutter frame of a scene",
        description="Render one rolling-shutter frame of a scene: every sensor row sees the "
        "flickering LEDs during its own exposure window. The output's extension picks what is "
        "written: .exr the linear radiance (with a PNG preview), .png the camera sensor's "
        "image, .jpg the phone's processed JPEG.",
        examples=["vlcsim render office --out office.png --width 640 --exposure-s 1.25e-4"])
    p.add_argument("scene", help="bundled scene name (see 'vlcsim scenes') or a scene .xml file")
    p.add_argument("--out", required=True, help="output .exr (linear radiance) or .png (camera)")
    p.add_argument("--strategy", default="single-pass",
                   choices=("single-pass", "basis", "row-by-row"))
    p.add_argument("--camera", default="iphone6", help="camera preset (see 'vlcsim cameras')")
    p.add_argument("--width", type=int, help="image width in pixels (preset scaled)")
    p.add_argument("--height", type=int, help="image height in pixels (preset scaled)")
    p.add_argument("--exposure-s", type=float,
                   help="exposure time per row (s) asked of the camera; one that integrates whole "
                   "rows (lumia1020) rounds it, and the output reports both")
    p.add_argument("--row-time-s", type=float, help="row readout time τ_row (s)")
    p.add_argument("--blanking-s", type=float, help="vertical blanking per frame (s)")
    p.add_argument("--t0-s", type=float, default=0.0, help="exposure start of row 0 of frame 0 (s)")
    p.add_argument("--frame-index", type=int, default=0,
                   help="frame K >= 0 of the video: it starts at t0 + K*(rows*row_time + blanking)")
    p.add_argument("--frequency-hz", type=float, help="override every LED's frequency (Hz)")
    p.add_argument("--waveform", choices=cli_kinds(),
                   help="override every LED's waveform (without it, the LEDs keep their kinds "
                   "and foreign lights are left alone)")
    p.add_argument("--duty", type=float, help="override every LED's duty cycle (0, 1)")
    p.add_argument("--bits", help="OOK bit sequence, e.g. 10110010 (with --waveform ook)")
    p.add_argument("--symbol-rate-hz", type=float, help="OOK bit rate (bits/s)")
    p.add_argument("--spp", type=int, default=16, help="samples per pixel")
    p.add_argument("--seed", type=int, default=0, help="sampler seed")
    p.add_argument("--iso", type=float, help="ISO for PNG (camera) output")
    p.add_argument("--encoding", choices=("gamma", "srgb", "linear"), default="gamma",
                   help="PNG output encoding: V = raw^(1/2.2) (Eq. 2.1), the sRGB OETF, or linear")
    p.add_argument("--bit-depth", type=int, choices=(8, 16), default=8, help="PNG bits per sample")
    p.add_argument("--bayer", action="store_true",
                   help="PNG: one colour per pixel through the preset's Bayer pattern, demosaiced")
    p.add_argument("--sensor-engine", choices=("numpy", "drjit"), default="numpy",
                   help="PNG/JPG: the numpy sensor (default, the reference) or the same model as "
                        "one Dr.Jit kernel (docs/sensor.md; no --blooming)")
    p.add_argument("--spectral", action="store_true",
                   help="spectral rendering to raw camera RGB (needs VLCSIM_VARIANT=*_spectral)")
    p.add_argument("--camera-sensitivities", default=None,
                   help="colour-science camera sensitivity dataset for --spectral")
    p.add_argument("--led-spd", default=None, help="colour-science light source for --spectral")
    p.add_argument("--roi", help="x0,y0,x1,y1: render only this window of the full frame (pixels, "
                   "x1/y1 excluded; native row timing; .exr output)")
    p.add_argument("--rois", help="x0,y0,x1,y1;x0,y0,x1,y1;...: render these windows into a "
                   "full-size frame that is zero elsewhere")
    p.add_argument("--no-preview", action="store_true", help="no PNG preview next to an EXR")
    p.add_argument("--world-from-camera", default=None,
                   help="camera pose: 16 comma-separated numbers (row-major 4x4, OpenCV camera "
                        "axes x right, y down, z forward) or a JSON file holding that matrix")
    p.add_argument("--isp", default=None,
                   help="ISP preset for .jpg output (default: the camera's, else 'neutral')")
    p.add_argument("--jpeg-quality", type=int, default=None, help="JPEG quality 1-100 (.jpg)")
    p.add_argument("--chroma-subsampling", choices=("4:4:4", "4:2:2", "4:2:0"), default=None,
                   help="JPEG chroma subsampling (.jpg)")
    p.add_argument("--raw", default=None,
                   help="also write the Bayer raw: 16-bit PNG + JSON sidecar (black/white level, "
                        "CFA pattern, metadata)")
    p.add_argument("--blooming", action="store_true",
                   help="sensor: charge above the full well spills along the columns")
    p.add_argument("--psf-sigma-px", type=float, default=0.0, help="optics: Gaussian blur σ (px)")
    p.add_argument("--defocus-px", type=float, default=0.0, help="optics: defocus disc radius (px)")
    p.add_argument("--glare-fraction", type=float, default=0.0,
                   help="optics: share of the flux in the veiling-glare tail")
    p.add_argument("--glare-radius-px", type=float, default=4.0,
                   help="optics: glare tail core radius (px)")
    p.add_argument("--no-distortion", action="store_true",
                   help="optics: no lens distortion (with the other optics flags)")
    p.add_argument("--json", action="store_true",
                   help="print a JSON summary as the only stdout (messages go to stderr)")
    p.set_defaults(func=run)


def override_waveforms(leds, *, waveform=None, **values) -> dict:
    """``led_id → Waveform`` after applying the CLI's overrides to every LED (empty if none).

    ``values`` are the overrides (``frequency_hz``, ``duty``, ``bits``, ``symbol_rate_hz``; None
    where not given). Each LED becomes ``waveform`` (else keeps its kind) built by that kind's
    :meth:`~vlcsim.waveforms.Waveform.from_overrides`; LEDs of a kind the command line does not
    set (foreign lights, FSK) keep their waveform when ``waveform`` is None. An override that no
    resulting kind reads is refused.
    """
    from vlcsim.errors import check_choice
    from vlcsim.waveforms import WAVEFORMS

    if waveform is not None:
        check_choice("--waveform", waveform, sorted(WAVEFORMS))
    given = {k: v for k, v in values.items() if v is not None}
    if waveform is None and not given:
        return {}
    kinds = {led.led_id: waveform or led.waveform.kind for led in leds}
    settable = {k: WAVEFORMS[kind] for k, kind in kinds.items()
                if WAVEFORMS[kind].overrides is not None}
    for name, value in given.items():
        if not any(name in cls.overrides for cls in settable.values()):
            readers = [k for k, c in WAVEFORMS.items() if c.overrides and name in c.overrides]
            raise ParameterError(OVERRIDE_FLAGS.get(name, name), value,
                                 "only with --waveform " + " or ".join(readers))
    out = {}
    for led in leds:
        cls = settable.get(led.led_id)
        if cls is None and waveform is not None:  # not offered by argparse; a caller's kind
            cls = WAVEFORMS[waveform]
        if cls is not None:
            out[led.led_id] = cls.from_overrides(led.waveform, led.led_id, **{
                k: values.get(k) for k in cls.overrides})
    return out


def parse_pose(value: str):
    """``world_from_camera`` (4×4) from 16 comma-separated numbers or a JSON file of the matrix."""
    import json

    import numpy as np

    expected = ("16 comma-separated numbers (row-major 4x4, last row 0,0,0,1) or a JSON file "
                "holding that matrix")
    from vlcsim.io import read_input_text

    path = Path(value)
    is_file = path.suffix.lower() == ".json"  # a regular file within the bound, or an error
    text = read_input_text(path, kind="json", name="--world-from-camera") if is_file else value
    try:
        numbers = json.loads(text) if is_file else [float(v) for v in value.split(",")]
        m = np.asarray(numbers, dtype=np.float64).reshape(4, 4)
    except (ValueError, TypeError, RecursionError):
        raise ParameterError("--world-from-camera", value, expected) from None
    if not np.all(np.isfinite(m)) or not np.allclose(m[3], (0, 0, 0, 1)) or \
            not np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-6) or \
            np.linalg.det(m[:3, :3]) <= 0:
        raise ParameterError("--world-from-camera", value, expected + " with a rotation block")
    return m


def optics_lens(args):
    """The :class:`vlcsim.optics.Lens` of the optics flags (None when none is given)."""
    from vlcsim.optics import Lens

    given = (args.psf_sigma_px, args.defocus_px, args.glare_fraction)
    if not any(given) and not args.no_distortion:
        return None
    return Lens(sigma_px=args.psf_sigma_px, defocus_radius_px=args.defocus_px,
                glare_fraction=args.glare_fraction, glare_radius_px=args.glare_radius_px,
                distortion=not args.no_distortion)


def isp_settings(args, camera):
    """The ISP of a .jpg output: ``--isp`` or the camera's preset (else neutral), with overrides."""
    from dataclasses import replace

    from vlcsim.isp import ISP_PRESETS, get_isp

    name = args.isp or (camera.name if camera.name in ISP_PRESETS else "neutral")
    settings = get_isp(name)
    changes = {k: v for k, v in (("jpeg_quality", args.jpeg_quality),
                                 ("chroma_subsampling", args.chroma_subsampling)) if v is not None}
    return replace(settings, **changes) if changes else settings


def check_output(path: Path, flag: str = "--out") -> Path:
    """Refuse an output path that cannot be written, before any work: a directory, a parent that is
    a file, or a folder where no file can be created."""
    path = Path(path)
    if path.is_dir():
        raise ParameterError(flag, str(path), "a file path, not a directory")
    folder = path.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise ParameterError(flag, str(path), f"a path below a folder ({folder} is a file)")
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise ParameterError(flag, str(path), f"a writable folder ({folder}: {err.strerror})") \
            from None
    return path


def window_options(args, camera, *, png: bool) -> dict:
    """``roi=``/``rois=`` for :func:`vlcsim.render.render` from ``--roi``/``--rois``, checked."""
    from vlcsim.render import Window

    if args.roi is not None and args.rois is not None:
        raise ParameterError("--rois", args.rois, "either --roi or --rois, not both")
    if args.roi is not None:
        if png:
            raise ParameterError("--roi", args.roi, "an .exr output (the camera model needs the "
                                 "whole frame: use --rois for a full-size frame)")
        return {"roi": Window.parse(args.roi, camera.width, camera.height, "--roi")}
    if args.rois is not None:
        parts = [w for w in args.rois.split(";") if w.strip()]
        if not parts:
            raise ParameterError("--rois", args.rois, "windows x0,y0,x1,y1 separated by ';'")
        return {"rois": [Window.parse(w, camera.width, camera.height, "--rois") for w in parts]}
    return {}


def run(args) -> int:
    from vlcsim.io import atomic_path, preview_png, print_json
    from vlcsim.render import render, resolve_camera
    from vlcsim.scene import parse_leds, scene_path

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".exr", ".png", ".jpg", ".jpeg"):
        raise ParameterError("--out", args.out, "a path ending in .exr, .png or .jpg")
    if args.iso is not None and suffix == ".exr":
        raise ParameterError("--iso", args.iso, "only with a .png or .jpg output (camera model)")
    for flag, value in (("--isp", args.isp), ("--jpeg-quality", args.jpeg_quality),
                        ("--chroma-subsampling", args.chroma_subsampling)):
        if value is not None and suffix not in (".jpg", ".jpeg"):
            raise ParameterError(flag, value, "only with a .jpg output (the phone's ISP)")
    if (args.raw is not None or args.blooming) and suffix == ".exr":
        raise ParameterError("--raw" if args.raw else "--blooming", args.raw or True,
                             "a .png or .jpg output (the sensor model)")
    if args.blanking_s is not None and args.frame_index == 0:
        raise ParameterError("--blanking-s", args.blanking_s, "a frame index --frame-index K >= 1 "
                             "(blanking delays frames K >= 1; frame 0 does not depend on it)")
    preview = out.with_suffix(".preview.png") if out.suffix.lower() == ".exr" \
        and not args.no_preview else None
    check_output(out)
    if preview is not None:
        check_output(preview, "--out (its preview)")
    if args.raw is not None:
        check_output(Path(args.raw), "--raw")
    pose = None if args.world_from_camera is None else parse_pose(args.world_from_camera)
    lens = optics_lens(args)
    camera = resolve_camera(args.camera, args.width, args.height)
    if args.iso is not None:
        camera.check_iso(args.iso)  # the camera's ISO range, before the render, not after it
    isp = isp_settings(args, camera) if suffix in (".jpg", ".jpeg") else None
    windows = window_options(args, camera, png=out.suffix.lower() != ".exr")
    leds = parse_leds(scene_path(args.scene))
    waveforms = override_waveforms(leds, waveform=args.waveform, frequency_hz=args.frequency_hz,
                                   duty=args.duty, bits=args.bits,
                                   symbol_rate_hz=args.symbol_rate_hz)
    spectral = None
    if args.spectral or args.camera_sensitivities or args.led_spd:
        from vlcsim.spectral import DEFAULT_CAMERA, DEFAULT_LED, SpectralCamera

        spectral = SpectralCamera(camera_sensitivities=args.camera_sensitivities or DEFAULT_CAMERA,
                                  led_spd=args.led_spd or DEFAULT_LED)
    frame = render(args.scene, camera=camera, spectral=spectral, exposure_s=args.exposure_s,
                   row_time_s=args.row_time_s, blanking_s=args.blanking_s, t0_s=args.t0_s,
                   frame_index=args.frame_index, spp=args.spp, seed=args.seed,
                   strategy=args.strategy, waveforms=waveforms, progress=True, **windows,
                   camera_pose=None if pose is None else (lambda _t: pose))
    if lens is not None:
        # The composed-frame approximation (docs/optics_isp.md): the optics act after the rows
        # integrated; exact per-basis optics is the render package's (a basis render).
        from dataclasses import replace as _replace

        from vlcsim.optics import apply_optics

        frame = _replace(frame, radiance=apply_optics(frame.radiance, camera=camera, lens=lens,
                                                      step_px=8))
        frame.metadata["optics"] = {**lens.__dict__, "applied_to": "composed frame"}
    try:
        if out.suffix.lower() == ".exr":
            with atomic_path(out) as tmp:  # the EXR appears only once its preview is written
                frame.write_exr(tmp)
                if preview is not None:
                    preview_png(preview, frame.radiance)
        else:
            from vlcsim.io import write_png
            from vlcsim.sensor import NoiseSwitches, apply_sensor

            kwargs = {} if args.iso is None else {"iso": args.iso}
            phone = isp is not None or args.raw is not None
            sensed = apply_sensor(frame.radiance, camera=camera,
                                  exposure_s=frame.metadata["timing"]["exposure_s"],
                                  seed=args.seed, output="raw" if phone else args.encoding,
                                  bit_depth_out=args.bit_depth, bayer=args.bayer or phone,
                                  noise=NoiseSwitches(blooming=args.blooming),
                                  engine=args.sensor_engine, **kwargs)
            levels = {"black_level_dn": sensed.black_level_dn,
                      "white_level_dn": sensed.white_level_dn}
            if args.raw is not None:
                from vlcsim.isp import write_raw

                write_raw(args.raw, sensed.raw_dn, bayer_pattern=camera.bayer_pattern,
                          metadata={"sensor": sensed.metadata, "render": frame.metadata},
                          **levels)
            if isp is not None:
                from vlcsim.isp import phone_jpeg

                data, _ = phone_jpeg(sensed.raw_dn, settings=isp, bayer_pattern=camera.bayer_pattern,
                                     **levels)
                with atomic_path(out) as tmp:
                    tmp.write_bytes(data)
            elif phone:  # --raw with a .png: the mosaic demosaiced and encoded as without it
                from vlcsim.sensor.cfa import demosaic
                from vlcsim.sensor.encoding import encode

                write_png(out, encode(demosaic(sensed.raw_dn, camera.bayer_pattern),
                                      output=args.encoding, black=sensed.black_level_dn,
                                      white=sensed.white_level_dn, bits=args.bit_depth,
                                      gamma=sensed.gamma))
            else:
                write_png(out, sensed.image)
    except OSError as err:
        raise ParameterError("--out", str(out), f"a writable path ({err.strerror or err})") from None
    summary = {"out": str(out), **{k: frame.metadata[k] for k in
                                   ("scene", "strategy", "spp", "seed", "variant", "timing",
                                    "frame_index")}}
    t = frame.metadata["timing"]
    asked = t.get("requested_exposure_s", t["exposure_s"])
    requested = "" if asked == t["exposure_s"] else f" (requested {asked:g} s)"
    message = (f"wrote {out} ({camera.width}x{camera.height}, {args.strategy}, {args.spp} spp, "
               f"exposure {t['exposure_s']:g} s{requested}, row time {t['row_time_s']:g} s, "
               f"frame {args.frame_index})")
    if args.json:
        print(message, file=sys.stderr)
        print_json(summary)
    else:
        print(message)
    return 0
