"""False ids and tag detection rate among foreign lights (scene ``office_interference``).

Each pose of the interference scene is rendered once per emitter and once for the ambient light
(``render_basis``); every frame is composed for its exposure, frame start (which sets every
light's phase) and tag phases, exposed by the sensor model at its ISO (``apply_sensor``) and
detected (:func:`vlcsim.detect.detect`) with each candidate plan. The foreign lights are a
fluorescent strip, two PWM downlights, a screen and a triac-dimmed sconce; the 0.24 m downlight's
PWM rate is drawn per frame, log-uniform in 200 Hz – 20 kHz (the 0.16 m one's in 5–20 kHz, which
row sampling aliases into the band), away from every candidate (its row-folded fundamental more
than one main lobe of its blob from each, its 2nd–7th harmonics above −20 dB more than half a
lobe: ``check_plan(foreign_hz=…)``; a light on a channel *is* that tag to any detector; the draws
refused are counted). The safe plan is also kept off the 100 Hz mains ripple's harmonics. A
detection is correct when its id is the tag whose projected centre is within :data:`MATCH_PX`;
any other id is a false id. A visible tag's SNR is the detector's at its own candidate over its
blob, before the decision (``detect(spectra=…)``). :func:`real` counts the same on the real
Luxapose photos, with the rig's plan and with the plan of the issue's photos (2/3/4/5 kHz: there
the 2500 and 3500 Hz LEDs are foreign lights). Intervals: Wilson 95% (``scipy.stats.binomtest``).

The report entry (:func:`run`) tabulates, per plan, frames, false ids, the Wilson 95% upper bound
of the false-id frame rate and the detection rate of tags at SNR ≥ 14 dB.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from vlcsim.camera import get_preset
from vlcsim.detect import detect
from vlcsim.detect.plans import check_plan, suggest_plan
from vlcsim.detect.spectrum import SNR_THRESHOLD_DB
from vlcsim.positioning.geometry import project_points
from vlcsim.report.entry import Entry, command, pick, row
from vlcsim.waveforms import PWM, Square, is_tag

NAME = "false_ids"
TITLE = "Beyond the thesis — false ids among foreign lights (office_interference)"

SCENE = "office_interference"
TAGS = ("A", "B", "C", "D")
MATCH_PX = 45.0  # about half a panel's image (90 px): a tag cut by the frame's border still matches
MAINS_HZ = (100.0,)  # the 50 Hz lights' ripple
TAG_ROWS = 90  # a 0.3 m panel at 640×480
DOWNLIGHT_ROWS = 48  # the 0.16 m downlight P2 (P1, 0.24 m: 72 rows)
REAL_EXPECTED = {"small_blob.jpg": {2000, 2500, 3000, 3500, 4000},
                 "2014-02-27--18-15-03-62.jpg": {3000, 3500, 4000}}
# The second plan makes the 2500 and 3500 Hz LEDs foreign lights ~500 Hz from a channel.
REAL_PLANS = {"rig 2/2.5/3/3.5/4 kHz": [2000.0, 2500.0, 3000.0, 3500.0, 4000.0],
              "issue 2/3/4/5 kHz": [2000.0, 3000.0, 4000.0, 5000.0]}


def plans(cam) -> dict:
    """Candidate plans: one the checker finds safe for the panels, and the unsafe harmonic one."""
    safe = suggest_plan(cam, 4, f_min_hz=600.0, exposure_s=1e-4, samples=TAG_ROWS,
                        min_level_db=-20.0, step_hz=50.0, foreign_hz=MAINS_HZ)
    return {"safe " + "/".join(f"{f:g}" for f in safe): dict(zip(TAGS, safe, strict=True)),
            "harmonic 1.4/2.8/4.2/5.6 kHz": dict(zip(TAGS, (1400.0, 2800.0, 4200.0, 5600.0),
                                                     strict=True))}


def poses(scene) -> list:
    """The scene's camera (looking up), tilted 12° about its x axis, and moved and tilted about y."""
    def turn(axis, deg):
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        r = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]]}[axis]
        m = np.eye(4)
        m[:3, :3] = r
        return m
    base = scene.world_from_camera
    moved = base.copy()
    moved[:3, 3] += [0.25, -0.15, 0.1]
    return [base, base @ turn("x", 12.0), moved @ turn("y", -10.0)]


def wilson(k: int, n: int) -> list:
    """Wilson 95% interval of a proportion k/n (``[nan, nan]`` for n = 0)."""
    if n == 0:
        return [float("nan"), float("nan")]
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return [float(ci.low), float(ci.high)]


def foreign_clear(cam, plan: dict, line_hz: float, exposure_s: float) -> bool:
    """Whether a foreign line and its harmonics (down to −20 dB) keep off every channel of
    ``plan`` for the downlight's blob (:func:`vlcsim.detect.plans.check_plan`)."""
    check = check_plan(cam, plan, exposure_s=exposure_s, samples=DOWNLIGHT_ROWS,
                       foreign_hz=[line_hz], min_level_db=-20.0)
    return not any(str(c.a).startswith("foreign") for c in check.conflicts)


def interference_source(width: int = 640, spp: int = 4, seed: int = 0, pose_count: int = 3):
    """``(camera, scene, [(basis, tag centres {id: (x, y)})] per pose)`` of the interference scene."""
    from vlcsim.render import render_basis
    from vlcsim.scene import load_scene

    cam = get_preset("iphone6").scaled(width)
    scene = load_scene(SCENE, camera=cam, spp=spp)
    out = []
    for pose in poses(scene)[:pose_count]:
        basis = render_basis(scene, spp=spp, seed=seed, world_from_camera=pose)
        centres = {}
        for led in scene.leds:
            if not is_tag(led.waveform):
                continue
            (uv,), (depth,) = project_points(led.centre_m, pose, cam, lens=False)
            if depth > 0:  # every tag in front: one cut by the border is matched too
                centres[led.led_id] = (float(uv[0]), float(uv[1]))
        out.append((basis, centres))
    return cam, scene, out


def compose_frame(scene, basis, waveforms: dict, *, exposure_s: float, t0_s: float, iso,
                  seed: int) -> np.ndarray:
    """The sensor's 8-bit frame of one pose for ``waveforms`` (the scene's, overridden)."""
    from vlcsim.render import compose, row_means, timing_for
    from vlcsim.sensor import apply_sensor

    cam = scene.camera
    means = row_means(scene, timing_for(cam, exposure_s=exposure_s, t0_s=t0_s), waveforms)
    return apply_sensor(compose(basis, means), camera=cam, exposure_s=exposure_s, iso=iso,
                        seed=seed).image


def score(dets, spectra, centres: dict, width: int, height: int) -> dict:
    """Correct and false ids of one frame, and each visible tag's (SNR, found)."""
    def nearest(c):
        if not centres:
            return None
        k, d = min(((k, np.hypot(c[0] - x, c[1] - y)) for k, (x, y) in centres.items()),
                   key=lambda t: t[1])
        return k if d <= MATCH_PX else None
    correct = {d.led_id for d in dets if nearest(d.centroid_px) == d.led_id}
    false = [d for d in dets if nearest(d.centroid_px) != d.led_id]
    tags = {}
    for k, (x, y) in centres.items():
        if not (MATCH_PX <= x < width - MATCH_PX and MATCH_PX <= y < height - MATCH_PX):
            continue  # counted for the detection rate only when wholly in view
        snr = [s.snr_db[k] for s in spectra if nearest(s.centroid_px) == k]
        tags[k] = (max(snr) if snr else -np.inf, k in correct)
    return {"false": false, "tags": tags}


def synthetic(*, exposures=(1e-4,), iso_factors=(1.0,), phases: int = 4, spp: int = 2,
              pose_count: int = 1, seed: int = 11, progress=None) -> dict:
    """Count false ids and the tag detection rate per plan of :func:`plans` over
    ``pose_count`` poses × ``exposures`` (s) × ISO (``iso_factors`` × base ISO) × ``phases``
    frames, each with its own frame start, tag phases and PWM rates drawn from ``seed``."""
    cam, scene, views = interference_source(spp=spp, pose_count=pose_count)
    isos = [f * cam.base_iso for f in iso_factors]
    base_waves = {led.led_id: led.waveform for led in scene.leds}
    rng = np.random.default_rng(seed)
    results = {}
    for name, plan in plans(cam).items():
        check = check_plan(cam, plan, exposure_s=1e-4, samples=TAG_ROWS, min_level_db=-20.0)
        frames = false_ids = false_frames = refused = 0
        tag_n = tag_found = strong_n = strong_found = 0
        examples = []
        for v, (basis, centres) in enumerate(views):
            for exposure in exposures:
                for iso in isos:
                    for _ in range(phases):
                        rates = []
                        for lo, hi in ((200.0, 20000.0), (5000.0, 20000.0)):  # P1, P2
                            while True:  # a PWM rate whose lines keep off every channel
                                pwm = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
                                if foreign_clear(cam, plan, pwm, exposure):
                                    break
                                refused += 1
                            rates.append(pwm)
                        waves = dict(base_waves)
                        waves.update({k: Square(f, phase_rad=float(rng.uniform(0, 2 * np.pi)))
                                      for k, f in plan.items()})
                        waves["P1"] = PWM(rates[0], duty=float(rng.uniform(0.2, 0.8)))
                        waves["P2"] = PWM(rates[1], duty=float(rng.uniform(0.1, 0.5)))
                        img = compose_frame(scene, basis, waves, exposure_s=exposure,
                                            t0_s=float(rng.uniform(0, 1.0)), iso=iso,
                                            seed=int(rng.integers(2**31)))
                        spectra = []
                        dets = detect(img, camera=cam, candidates_hz=plan, spectra=spectra)
                        s = score(dets, spectra, centres, cam.width, cam.height)
                        if progress:
                            progress(f"{name}: frame {frames + 1}")
                        frames += 1
                        false_ids += len(s["false"])
                        false_frames += bool(s["false"])
                        if s["false"] and len(examples) < 5:
                            examples.append({"pose": v, "exposure_s": exposure, "iso": iso,
                                             "pwm_hz": rates, "ids": [
                                                 [d.led_id, d.peak_frequency_hz, d.snr_db,
                                                  list(d.centroid_px)] for d in s["false"]]})
                        for snr, found in s["tags"].values():
                            tag_n += 1
                            tag_found += found
                            if snr >= SNR_THRESHOLD_DB:
                                strong_n += 1
                                strong_found += found
        results[name] = {
            "plan_hz": plan, "checker_safe": check.safe, "conflicts": len(check.conflicts),
            "frames": frames, "false_ids": false_ids, "frames_with_false_id": false_frames,
            "false_id_frame_rate_ci95": wilson(false_frames, frames),
            "tags_visible": tag_n, "tags_found": tag_found,
            "tags_snr_ge_14db": strong_n, "tags_found_snr_ge_14db": strong_found,
            "detection_rate_snr_ge_14db": strong_found / strong_n if strong_n else float("nan"),
            "detection_rate_ci95": wilson(strong_found, strong_n),
            "pwm_draws_refused": refused, "false_id_examples": examples}
    return results


def real(folder) -> dict:
    """False ids on the real Luxapose photos in ``folder`` with each of :data:`REAL_PLANS`
    (``{}`` when the folder is absent)."""
    from vlcsim.io import read_image

    folder = Path(folder)
    out = {}
    if not folder.is_dir():
        return out
    for name, expected in REAL_EXPECTED.items():
        img = read_image(folder / name)
        for plan_name, plan in REAL_PLANS.items():
            dets = detect(img, camera="lumia1020", candidates_hz=plan)
            found = [round(d.frequency_hz) for d in dets]
            wanted = expected & {round(f) for f in plan}
            false = [f for f in found if f not in wanted] + [
                f for f in set(found) if found.count(f) > 1]
            out[f"{name} | {plan_name}"] = {
                "expected_hz": sorted(wanted), "found_hz": sorted(found), "false_ids": len(false),
                "tags_found": len(wanted & set(found)), "tags_expected": len(wanted)}
    return out




def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """The false-id table per plan: ``tiny`` 2 frames, ``quick`` 100, ``full`` 1008 per plan."""
    exposures, iso_factors, phases, poses_n, spp = pick(
        scale, ((1e-4,), (1.0,), 2, 1, 2), ((1e-4,), (1.0,), 100, 1, 2),
        ((5e-5, 1e-4, 2e-4), (1.0, 4.0), 56, 3, 4))
    res = synthetic(exposures=exposures, iso_factors=iso_factors, phases=phases, spp=spp,
                    pose_count=poses_n, seed=11 + seed)
    setting = (f"{poses_n} pose(s) × {len(exposures)} exposure(s) × {len(iso_factors)} ISO × "
               f"{phases} frames, {spp} spp, 640×480 iPhone 6 crop")
    rows = []
    for name, r in res.items():
        plan = name.split()[0]
        why = ("safe by check_plan" if r["checker_safe"] else
               f"unsafe by check_plan ({r['conflicts']} conflicts)")
        rows += [
            row(f"{plan} plan: frames", None, r["frames"], "frames", f"{name}; {setting}"),
            row(f"{plan} plan: false ids", None, r["false_ids"], "ids",
                f"{why}; a detection farther than {MATCH_PX:g} px from its tag's projected centre, "
                f"or of another id; {r['pwm_draws_refused']} PWM draws refused as on a channel"),
            row(f"{plan} plan: frames with a false id, Wilson 95% upper bound", None,
                r["false_id_frame_rate_ci95"][1], "fraction",
                f"{r['frames_with_false_id']}/{r['frames']} frames; beyond the thesis (no foreign "
                "lights there)"),
            row(f"{plan} plan: detection rate of tags at SNR ≥ 14 dB", None,
                r["detection_rate_snr_ge_14db"] if r["tags_snr_ge_14db"] else 0.0, "fraction",
                f"{r['tags_found_snr_ge_14db']}/{r['tags_snr_ge_14db']} wholly visible tags, "
                f"Wilson 95% [{r['detection_rate_ci95'][0]:.3f}, {r['detection_rate_ci95'][1]:.3f}]"
                + ("" if r["tags_snr_ge_14db"] else "; no tag reached 14 dB: 0 reported")),
        ]
    return Entry(NAME, TITLE, [], rows, command(NAME, scale, seed),
                 summary=f"office_interference, {setting}; the safe plan from suggest_plan and the "
                         "harmonic 1.4/2.8/4.2/5.6 kHz plan")
