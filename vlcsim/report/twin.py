"""The ``luxapose_rig`` twin against the real Luxapose photos, per LED (issue 10 "What it must show").

For each photo in the photos folder (:func:`photos_folder`: ``vlcsim report --photos DIR``, else
``$VLCSIM_REAL_PHOTOS``, else :data:`REAL`, the checkout's ``../shared/real/luxapose/``), in the
sensor's orientation (the portrait photo is rotated by 90°: a rotation, so PnP and the render stay
consistent; only the readout direction's sign, hence the band phase, is lost):

1. detect the LEDs (:func:`vlcsim.detect.detect`, candidates 2000…4000 Hz) and solve PnP against
   the twin's LED map (:mod:`vlcsim.positioning.static`; with three LEDs the P3P solution whose
   blob sizes fall as 1/distance, :func:`pick_p3p`): the camera's world_from_camera;
2. render, at that pose (the domes turned towards the camera: ``cam_x/y/z``), a window of the
   native 7712×4352 sensor around each detected LED: a
   cropped preset (native pixels, focal length and τ_row, principal point moved) whose row 0 is
   sensor row ``y0``, so its exposure starts at ``t0 = y0·τ_row`` — the native timing without
   rendering the 33 MP frame;
3. sensor (lumia1020, ISO 100, Bayer raw, asked for the EXIF :data:`REQUESTED_EXPOSURE_S`,
   60 µs, which the camera model integrates as :data:`EXPOSURE_S`, two row times, see there)
   → the lumia1020 ISP → JPEG (q 95, 4:2:0);
4. measure the same window of the real photo and of the twin with :func:`vlcsim.compare.measure`
   (all five candidates, as in the whole photo) and judge each LED by :data:`CRITERIA`.

The LED phases of the real photo are unknown (the twin's are arbitrary): only phase-free numbers
are compared. The report entry (:func:`run`) tabulates, per LED, the real and the twin's value of
each criterion and how many criteria hold; at ``--full`` also ``vlcsim fit-twin``'s criteria met
in sample and cross-validated (fitted on one photo, scored on the other, and the reverse:
:func:`fit_rows`, the reported figure); without the photos it returns one note row. The pose,
windows, measurement and criteria are :mod:`vlcsim.twin`'s.
"""

from __future__ import annotations

import os
import shlex
import warnings
from pathlib import Path

import numpy as np

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.report.entry import Entry, command, pick, row

# The criteria, the pose, the windows and the per-LED table are the twin library's (vlcsim.twin).
from vlcsim.twin import (
    CRITERIA,
    EXTRA_METRICS,
    RULES,
    UNITS,
    TooFewLedsError,
    led_table,
    passes,
    pick_p3p,
    window,
)

__all__ = ["CRITERIA", "EXTRA_METRICS", "RULES", "UNITS", "TooFewLedsError", "led_table", "passes",
           "pick_p3p", "window"]

NAME = "twin"
TITLE = "Beyond the thesis — the luxapose_rig twin against the real Luxapose photos, per LED"

#: The photos' folder beside a checkout (``../shared/real/luxapose``): the default where it exists.
REAL = Path(__file__).resolve().parents[3] / "shared" / "real" / "luxapose"
#: The environment variable naming the photos' folder (``vlcsim report --photos DIR`` wins).
PHOTOS_ENV = "VLCSIM_REAL_PHOTOS"
PHOTOS = ("small_blob.jpg", "2014-02-27--18-15-03-62.jpg")

FREQS = {"2000": 2000.0, "2500": 2500.0, "3000": 3000.0, "3500": 3500.0, "4000": 4000.0}
#: The exposure asked of the camera: the photos' EXIF 1/16667 s (60 µs), the lumia1020 preset's.
REQUESTED_EXPOSURE_S = get_preset("lumia1020").exposure_s
#: Row integration window (s), from the camera model: the lumia1020 preset integrates whole rows,
#: truncated (``exposure_rounding="floor"``), so the EXIF 60 µs (2.85 rows) gives two row times,
#: 42.07 µs (:meth:`vlcsim.camera.CameraPreset.integration_time_s`). The evidence: the photos'
#: band edges rise from 20 % to 80 % of the swing in 1.35 ± 0.02 rows (gray codes, unclipped
#: bands, 8 views); the twin's through the same sensor → ISP → JPEG in 1.53 rows at 60 µs and
#: 1.36 at two rows (a CMOS sensor integrates for whole row times when only its coarse
#: integration time is programmed; 60 µs truncates to two). The shorter window passes
#: the jittered edges' high frequencies (its sinc's first null moves from 0.35 to 0.5 cycles per
#: row): the photos' broadband spectral floor (docs/optics_isp.md).
EXPOSURE_S = get_preset("lumia1020").integration_time_s(REQUESTED_EXPOSURE_S)
ISO = 100.0

#: Driver-jitter draws whose median is the twin's value in the full report and the experiment.
DRAWS = 5


def photos_folder(photos=None) -> Path | None:
    """The folder of the real photos: ``photos`` (``vlcsim report --photos DIR``), else
    ``$VLCSIM_REAL_PHOTOS``, else :data:`REAL` where it exists (``None`` then: no photos)."""
    if photos:
        return Path(photos)
    if os.environ.get(PHOTOS_ENV):
        return Path(os.environ[PHOTOS_ENV])
    return REAL if REAL.is_dir() else None


def photos_in(folder=REAL) -> list[str]:
    """The JPEGs in ``folder`` (other photos of the rig too): :data:`PHOTOS` first where present,
    then the others by name."""
    names = sorted(p.name for p in Path(folder).glob("*") if p.suffix.lower() in (".jpg", ".jpeg"))
    return [n for n in PHOTOS if n in names] + [n for n in names if n not in PHOTOS]


def sensor_view(image: np.ndarray) -> np.ndarray:
    """The photo with the sensor's rows along image y (a portrait photo rotated by 90°)."""
    from vlcsim.twin import sensor_view as view

    return view(image)


def solve_pose(image, camera, leds) -> tuple[np.ndarray, list]:
    """(world_from_camera, detections) of a photo against the rig's LEDs
    (:func:`vlcsim.twin.solve_pose` with the rig's candidates :data:`FREQS`)."""
    from vlcsim.twin import solve_pose as solve

    return solve(image, camera, leds, FREQS)


def render_window(scene_params, pose, camera, win, *, spp: int, seed: int):
    """``(rgb, crop, seconds)``: the twin's phone JPEG (decoded RGB) of one native-timing window
    ``win`` at ``pose``, the cropped preset, and the render time (s)
    (:func:`vlcsim.twin.render_window` of ``luxapose_rig`` at the EXIF exposure, ISO 100)."""
    from vlcsim.twin import render_window as render

    return render("luxapose_rig", scene_params, pose, camera, win, spp=spp, seed=seed,
                  exposure_s=REQUESTED_EXPOSURE_S, iso=ISO)


def measure_led(rgb, crop, led_id, candidates=None):
    """BlobStats of LED ``led_id`` in a window (``None`` where not found; a failed measurement is
    a warning), detected against all the rig's candidates (``candidates``, default
    :data:`FREQS`) as in the whole photo (the default merge gap is the lowest candidate's
    period). The window is around that LED: a blob the detector finds but cannot name (too
    few band periods to tell the candidates apart) is measured as it
    (:func:`vlcsim.compare.measure`'s ``led_id``)."""
    from vlcsim.compare import measure

    try:
        stats = measure(rgb, camera=crop, candidates_hz=candidates or FREQS, led_id=led_id)
    except Exception as err:  # noqa: BLE001 — a failed measurement is a table entry
        warnings.warn(f"measure failed on LED {led_id}: {err}", stacklevel=2)
        return None
    blobs = [b for b in stats.blobs if b.led_id == led_id]
    return max(blobs, key=lambda b: b.snr_db) if blobs else None


def compare_led(real_rgb, sim_rgb, crop, led_id) -> list:
    """``[real, sim]`` :func:`measure_led` of LED ``led_id`` in the two windows."""
    return [measure_led(img, crop, led_id) for img in (real_rgb, sim_rgb)]


def jitter_draw(leds, k: int, params=None) -> dict:
    """Scene parameters of driver-jitter draw ``k``: each LED's jitter seed (``params``'
    ``led_<id>_jitter_seed`` where given, else the scene's) + 1000·k. The draws' tables do not
    depend on the render seed."""
    params = params or {}
    out = {}
    for led in leds:
        key = f"led_{led.led_id}_jitter_seed"
        out[key] = str(int(params.get(key, led.waveform.jitter_seed)) + 1000 * k)
    return out


def twin_photo(name: str, *, folder=REAL, params=None, spp: int = 4, seed: int = 1, leds=None,
               draws: int = 1, progress=None) -> dict:
    """``{"pose", "detected", "leds": {id: {"window", "render_s", metric: {real, sim, pass}}}}``
    for photo ``name`` in ``folder``; ``leds`` limits the LEDs compared (ids; ``None``: all found).

    The photo is one draw of the drivers' edge jitter, which moves a view's SNR by ±3–5 dB and
    its band period by up to 3 %: with ``draws`` > 1 each LED is rendered ``draws`` times
    (:func:`jitter_draw` ``k`` with render seed ``seed + k``) and the twin's value of each metric is
    the median over the draws (each draw's value in ``sim_draws``); ``render_s`` is their sum.

    A photo other than the native 7712×4352 is posed with the lumia1020 at its own pixels
    (:func:`vlcsim.twin.photo_camera`): a resized copy (same aspect ratio) with the preset
    scaled to its size (:meth:`~vlcsim.camera.CameraPreset.scaled`: τ_row grows as the rows
    shrink), a crop at the native pixel scale (centred principal point; PnP's rotation takes up
    the offset), a portrait one rotated by 90°; each LED's twin is rendered at native
    resolution and timing over the same field and resized to the photo's window by pixel-area
    averaging (``cv2.INTER_AREA``; not JPEG-encoded again, though a resized copy usually was),
    so both are measured at the photo's scale. ``window`` is in the photo's pixels; ``how``
    says which camera posed it. A photo that cannot be posed is a one-line
    :class:`ParameterError` (:class:`TooFewLedsError` with fewer than three LEDs)."""
    import cv2

    from vlcsim.errors import check_int
    from vlcsim.io import read_image
    from vlcsim.scene import list_leds
    from vlcsim.twin import photo_camera, to_native

    draws = check_int("draws", draws, 1)
    native = get_preset("lumia1020")
    real = sensor_view(read_image(Path(folder) / name))
    camera, how = photo_camera(real.shape, native)
    rig = list_leds("luxapose_rig")
    try:
        pose, found = solve_pose(real, camera, rig)
    except TooFewLedsError as err:  # say how the photo was taken (a crop, a resized copy)
        raise TooFewLedsError(err.name, err.value, f"{err.expected}; the photo taken as {how}, "
                              f"τ_row {camera.row_time_s * 1e6:.2f} µs") from None
    rows = {}
    for det in sorted(found, key=lambda d: d.frequency_hz):
        if leds is not None and det.led_id not in leds:
            continue
        win = window(det, camera)
        x0, y0, w, h = win
        crop, native_win = camera.cropped(w, h, x0=x0, y0=y0), to_native(win, camera, native)
        sim_blobs, seconds = [], 0.0
        for k in range(draws):
            scene_params = {**(params or {}), **jitter_draw(rig, k, params)}
            sim_rgb, _, t = render_window(scene_params, pose, native, native_win, spp=spp, seed=seed + k)
            if sim_rgb.shape[:2] != (h, w):
                sim_rgb = cv2.resize(sim_rgb, (w, h), interpolation=cv2.INTER_AREA)
            sim_blobs.append(measure_led(sim_rgb, crop, det.led_id))
            seconds += t
        real_blob = measure_led(real[y0:y0 + h, x0:x0 + w], crop, det.led_id)
        rows[det.led_id] = {"window": list(win), "render_s": seconds, **led_table(real_blob, sim_blobs)}
        if progress:
            progress(f"{name}: LED {det.led_id} Hz, window {w}×{h} at ({x0}, {y0}), {seconds:.1f} s")
    return {"pose": pose, "detected": sorted(d.led_id for d in found), "leds": rows, "how": how}


def native_window(win, camera, native) -> tuple[int, int, int, int]:
    """(x0, y0, w, h) of the native sensor covering window ``win`` of ``camera`` (the native
    camera scaled or cropped to a photo; the identity at native size): :func:`vlcsim.twin.to_native`."""
    from vlcsim.twin import to_native

    return to_native(win, camera, native)


def rows_of(name: str, res: dict, spp: int) -> list:
    """Report rows of one photo's :func:`twin_photo` result."""
    x, y, z = (float(v) for v in res["pose"][:3, 3])
    out = [row(f"{name}: LEDs detected", None, len(res["detected"]), "LEDs",
               "candidates 2000…4000 Hz; detected ids " + ", ".join(res["detected"])),
           row(f"{name}: PnP camera height", None, z, "m",
               f"world_from_camera from the detections and the rig map; x {x:.3f} m, y {y:.3f} m")]
    for led_id, t in res["leds"].items():
        met = [m for m, *_ in CRITERIA if t[m]["pass"]]
        missed = [m for m, *_ in CRITERIA if not t[m]["pass"]]
        out.append(row(f"{name} LED {led_id} Hz: criteria met", None, len(met), f"of {len(CRITERIA)}",
                       f"native-timing window {t['window'][2]}×{t['window'][3]} at "
                       f"({t['window'][0]}, {t['window'][1]}), {spp} spp; missed: "
                       + (", ".join(missed) or "none")))
        for metric, kind, tol in CRITERIA:
            e = t[metric]
            if not (np.isfinite(e["real"]) and np.isfinite(e["sim"])):
                continue  # not measured: counted as missed above
            rule = RULES[kind].format(tol)
            for side in ("real", "sim"):
                who = "real photo" if side == "real" else "twin"
                out.append(row(f"{name} LED {led_id} Hz: {metric}, {who}", None, e[side],
                               UNITS[metric], f"vlcsim.compare.measure; twin {rule} of the photo: "
                               + ("pass" if e["pass"] else "MISS")))
    return out


def run(scale: str, out_dir, seed: int = 0, *, photos=None) -> Entry:
    """Per LED, real vs twin: ``tiny`` the 4000 Hz LED of small_blob.jpg at 2 spp, ``quick`` every
    LED of small_blob.jpg (4 spp), ``full`` every photo in the folder (:func:`photos_in`; 4 spp,
    the median of :data:`DRAWS` jitter draws; a photo the twin cannot pose is a row of 0 LEDs
    compared that says why) and, with both bundled photos, ``vlcsim fit-twin``'s criteria in
    sample and cross-validated (:func:`fit_rows`); one note row without the photos. ``photos``: their folder
    (default :func:`photos_folder`'s)."""
    folder = photos_folder(photos)
    cmd = command(NAME, scale, seed) + (f" --photos {shlex.quote(str(photos))}" if photos else "")
    names = photos_in(folder) if folder is not None and folder.is_dir() else []
    names, leds, spp, draws = pick(scale, (PHOTOS[:1], {"4000"}, 2, 1), (PHOTOS[:1], None, 4, 1),
                                   (names, None, 4, DRAWS))
    missing = [n for n in names if folder is None or not (folder / n).is_file()]
    if not names or missing:
        if folder is None:
            where = f"the photos are absent (no {REAL})"
        elif not folder.is_dir():
            where = f"the photos folder {folder} is absent"
        else:
            where = f"the photos are absent (no {', '.join(missing) or 'JPEG'} in {folder})"
        note = {"quantity": "real Luxapose photos", "thesis": None, "vlcsim": None, "unit": "",
                "difference": None, "note": f"not run: {where}; give vlcsim report --photos DIR "
                                            f"or set {PHOTOS_ENV}"}
        return Entry(NAME, TITLE, [], [note], cmd, summary="the real photos are absent")
    rows = []
    for name in names:
        try:
            res = twin_photo(name, folder=folder, spp=spp, seed=1 + seed, leds=leds, draws=draws)
        except ParameterError as err:  # fewer than three LEDs, another camera's aspect ratio, …
            rows.append(row(f"{name}: LEDs compared", None, 0.0, "LEDs", f"not posed: {err}"))
            continue
        rows += rows_of(name, res, spp)
    fitted = ""
    if scale == "full" and all((folder / n).is_file() for n in PHOTOS):
        cv_rows, fitted = fit_rows(folder, spp=spp, draws=draws, seed=1 + seed)
        rows += cv_rows
    return Entry(NAME, TITLE, [], rows, cmd,
                 summary=f"{', '.join(names)}; LEDs {'4000 Hz' if leds else 'all detected'}, {spp} spp, "
                         f"median of {draws} driver-jitter draw(s), "
                         f"lumia1020 at {EXPOSURE_S * 1e6:.2f} µs (two rows), ISO 100, Bayer raw → ISP "
                         "→ JPEG q 95" + fitted)


def rig_map() -> list:
    """The rig's LED map (:class:`vlcsim.positioning.locate.MapLed`) from the bundled scene."""
    from vlcsim.positioning.locate import MapLed
    from vlcsim.scene import list_leds

    return [MapLed(led.led_id, float(led.waveform.frequency_hz), tuple(float(c) for c in led.centre_m))
            for led in list_leds("luxapose_rig")]


def fit_rows(folder, *, spp: int, draws: int, seed: int = 1) -> tuple[list, str]:
    """Rows of ``vlcsim fit-twin`` on the two bundled photos (:func:`vlcsim.twin.cross_validation`:
    the luminaires fitted into ``luxapose_rig``): per-LED criteria met in sample (fitted on both,
    scored on both) and cross-validated (fitted on one photo, scored on the other, and the
    reverse: the reported figure), and the summary's clause."""
    from vlcsim.twin import cross_validation, pose_photo

    camera, leds = get_preset("lumia1020"), rig_map()
    posed = [pose_photo(Path(folder) / name, camera, leds, FREQS) for name in PHOTOS]
    cv = cross_validation(posed, leds=leds, camera=camera, base="luxapose_rig",
                          exposure_s=REQUESTED_EXPOSURE_S, iso=ISO, refine=2, spp=spp, draws=draws,
                          seed=seed)
    ins = cv["in_sample"]
    folds = "; ".join(f"fitted on {', '.join(f['train'])}, scored on {', '.join(f['test'])}: "
                      f"{f['criteria_met']} of {f['criteria_total']}" for f in cv["folds"])
    rows = [row("fit-twin: per-LED criteria met, in sample", None, float(ins["criteria_met"]),
                f"of {ins['criteria_total']}", "vlcsim fit-twin's luminaires (radius "
                f"{1e3 * next(iter(ins['fit']['leds'].values()))['radius_m']:.1f} mm, cos^"
                f"{ins['fit']['beam_n']:.2f}) fitted on both photos, scored on both"),
            row("fit-twin: per-LED criteria met, cross-validated", None, float(cv["criteria_met"]),
                f"of {cv['criteria_total']}", "the reported figure: fitted on one photo, scored on "
                f"the other, and the reverse ({folds}); an LED the fitted photo does not show gets "
                "the common level")]
    share = cv["criteria_met"] / max(cv["criteria_total"], 1)
    return rows, (f"; fit-twin: {ins['criteria_met']} of {ins['criteria_total']} in sample, "
                  f"{cv['criteria_met']} of {cv['criteria_total']} ({share:.0%}) cross-validated")


def resolve_photos(paths=(), *, folder=None, quick: bool = False) -> list[Path]:
    """The photos to twin: ``paths``, else every JPEG in ``folder`` (default :data:`REAL`,
    :data:`PHOTOS` first; ``quick``: the first of them only). :class:`ParameterError` where
    there are none or one is missing."""
    folder = REAL if folder is None else Path(folder)
    paths = [Path(p) for p in paths] or [folder / n for n in
                                         (PHOTOS[:1] if quick else photos_in(folder))]
    if not paths:
        raise ParameterError("photos folder", str(folder), "JPEGs of the rig there")
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise ParameterError("photos", missing, "existing photo files")
    return paths


def twin_photos(paths, *, params=None, spp: int = 4, draws: int = DRAWS, seed: int = 1,
                say=print) -> dict:
    """:func:`twin_photo` on each photo of ``paths``, reported per LED through ``say``.

    Returns ``{"photos": {name: {"pose", "leds"} or {"error"}}, "params", "spp",
    "criteria_met", "criteria_total"}``, each photo under its file name (the second of two
    photos of one name under its path). A photo the twin cannot pose or measure (fewer than
    three LEDs, a size that is neither a resized copy nor a crop of the sensor, an unreadable
    file: any :class:`ParameterError`) is an ``error`` entry, said in one line, and the others
    go on; the scene parameters are checked first, so an unknown one stops the run before any
    photo.
    """
    from vlcsim.scene import read_scene_xml

    read_scene_xml("luxapose_rig", params=params)  # an unknown scene parameter: nothing to go on with
    result = {"photos": {}, "params": params, "spp": spp}
    met = total = 0
    for path in map(Path, paths):
        name = path.name if path.name not in result["photos"] else str(path)
        try:
            res = twin_photo(path.name, folder=path.parent, params=params, spp=spp, seed=seed,
                             draws=draws)
        except ParameterError as err:
            say(f"{name}: skipped: {err}")
            result["photos"][name] = {"error": str(err)}
            continue
        pose = res["pose"]
        say(f"{name}: {res.get('how', 'native')}; camera at {np.round(pose[:3, 3], 3).tolist()} m, "
            f"{len(res['detected'])} LEDs")
        for led_id, entry in res["leds"].items():
            x0, y0, w, h = entry["window"]
            say(f"  LED {led_id} Hz, window {w}×{h} at ({x0}, {y0}), render {entry['render_s']:.1f} s")
            for metric, e in entry.items():
                if isinstance(e, dict):
                    mark = "" if e["pass"] is None else ("  pass" if e["pass"] else "  MISS")
                    k, label = (1e6, metric[:-2] + "_us") if metric.endswith("_s") else (1, metric)
                    spread = (f"  [{k * np.nanmin(e['sim_draws']):.3f}, {k * np.nanmax(e['sim_draws']):.3f}]"
                              if np.isfinite(e.get("sim_draws", [np.nan])).any() else "")
                    say(f"    {label:<16} real {k * e['real']:9.3f}   sim {k * e['sim']:9.3f}"
                        f"{spread}{mark}")
            met += sum(1 for e in entry.values() if isinstance(e, dict) and e["pass"])
            total += sum(1 for e in entry.values() if isinstance(e, dict) and e["pass"] is not None)
        result["photos"][name] = {"pose": pose.tolist(), "leds": res["leds"]}
    say(f"criteria met: {met} of {total}")
    result["criteria_met"], result["criteria_total"] = met, total
    return result
