"""The rendered check: the prediction against the full chain at K sampled poses per camera.

Per camera, ``K`` poses are drawn (seeded) from the evaluated ones, half among those the model
gives a fix (of them, half among the PnP fixes where there are any) and half among the rest, so
every kind gets checked (fewer when a kind has fewer poses).
Each is rendered and run through the chain:

* the room as a population record (:class:`vlcsim.population.rooms.Room`: the planned box with
  its wall, ceiling and floor reflectances, the LEDs as the model's Lambertian disc tags, each on
  its channel), seen from the pose (:func:`vlcsim.population.rooms.load_room`, ``mi.load_dict``);
* rendered in one rolling-shutter pass (:func:`vlcsim.render.render`) at the metered exposure,
  then sensor (→ the phone's ISP and JPEG with ``isp``, :data:`vlcsim.isp.ISP_PRESETS`) →
  detector (:func:`vlcsim.chain.process_frame`, the CFAR rule) at the setup's ISO;
* the detector is told the plan's channels; a detected channel names the LED of that channel
  whose image from the prior (the true pose) is nearest the blob; a channel detected twice is
  dropped (the model's ambiguity rule), and so is a blob cut by the frame's edge (the model's
  *whole* rule); with ≥ 3 LEDs left, PnP with the hidden-edge refinement
  (:func:`vlcsim.chain.solve_refined_pose`, gravity from the true pose); with 1–2, the position
  from the LEDs with the orientation (and, for one LED, the height) an IMU gives
  (:func:`vlcsim.positioning.static.solve_pose_from_detections`, true values): the
  single-frame measurement the one-LED EKF is fed, not the filter's estimate.

A checked point keeps the predicted and simulated decodable ids, fix method and error (m).
Decode agreement at a point: the predicted and simulated fix methods agree (none / 1–2 tags /
PnP). ``p90_error_ratio`` is the simulated p90 error over the predicted p90 error of the single
frame's fix (``frame_error_m``: PnP's covariance, or for 1–2 tags the fix with the IMU's
orientation and height) at the points where both agree on a fix (``None`` without such points);
``p90_error_ratio_pnp`` the same over the PnP points alone. The EKF's steady-state figure, which
the planner's coverage uses at 1–2 tags, needs a sequence of frames and is not checked here (the
EKF's own Monte Carlo checks it: ``docs/positioning.md``).

The planner's default runs the check's frames through the ``neutral`` phone ISP and its JPEG
(quality 95): the centroid σ floor stands for the jitter of a phone's JPEG centroids, which the
sensor's image alone lacks.

Cost: one render per checked pose (640×480, 4 spp, max depth 3: about 2–4 s each on 2 cores
after Dr.Jit's kernels are compiled once, ~10 s) plus sensor and detector (< 1 s).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from vlcsim.errors import check_int
from vlcsim.plan.model import METHODS, Model, Poses

#: Render defaults of the check (samples per pixel, path depth).
SPP, MAX_DEPTH = 4, 3


@dataclass(frozen=True)
class CheckedPoint:
    """One checked pose: its index, camera, position (m), the predicted and the simulated
    decodable ids, methods and errors (m; ``None`` without a fix)."""

    camera: str
    index: tuple
    position_m: tuple
    predicted_ids: tuple
    predicted_method: str
    predicted_error_m: float | None
    predicted_frame_error_m: float | None
    simulated_ids: tuple
    simulated_method: str
    simulated_error_m: float | None
    seconds: float

    @property
    def agree(self) -> bool:
        return self.predicted_method == self.simulated_method

    def to_dict(self) -> dict:
        return {"camera": self.camera, "index": list(self.index),
                "position_m": list(self.position_m),
                "predicted": {"decodable_ids": list(self.predicted_ids),
                              "decodable": len(self.predicted_ids) > 0,
                              "method": self.predicted_method,
                              "error_m": self.predicted_error_m,
                              "frame_error_m": self.predicted_frame_error_m},
                "simulated": {"decodable_ids": list(self.simulated_ids),
                              "decodable": len(self.simulated_ids) > 0,
                              "method": self.simulated_method,
                              "error_m": self.simulated_error_m},
                "decode_agrees": self.agree, "seconds": self.seconds}


def pick_points(model: Model, evaluation, *, per_camera: int, seed: int) -> list[tuple]:
    """``[(camera, (i, j)), …]``: ``per_camera`` pose indices per camera, half with a predicted
    fix (half of those PnP, where any) and half without (seeded; see the module doc)."""
    k = check_int("check_points", per_camera, 0, 1000)
    rng = np.random.default_rng([int(seed), 24])
    out = []
    for s in model.setups:
        method = evaluation.maps[s.name].method
        flat = method.ravel()
        pnp, ekf, none = (np.flatnonzero(flat == m) for m in (2, 1, 0))
        n_fix = min(len(pnp) + len(ekf), max(k - min(len(none), k // 2), 0))
        n_pnp = min(len(pnp), (n_fix + 1) // 2)
        n_ekf = min(len(ekf), n_fix - n_pnp)
        n_pnp = min(len(pnp), n_fix - n_ekf)
        n_none = min(len(none), k - n_pnp - n_ekf)
        chosen = np.concatenate([rng.choice(pnp, n_pnp, replace=False),
                                 rng.choice(ekf, n_ekf, replace=False),
                                 rng.choice(none, n_none, replace=False)]).astype(int)
        out += [(s.name, tuple(int(v) for v in np.unravel_index(c, method.shape)))
                for c in sorted(chosen)]
    return out


def planned_room(model: Model, positions_m, frequencies_hz, setup):
    """The population :class:`~vlcsim.population.rooms.Room` of the planned room and layout."""
    from vlcsim.population.rooms import Room as RoomRecord

    r = model.room
    emitters = tuple(model.led.emitter(f"T{i}", p, f) for i, (p, f) in
                     enumerate(zip(np.asarray(positions_m, float), frequencies_hz, strict=True)))
    plan = {e.led_id: float(f) for e, f in zip(emitters, frequencies_hz, strict=True)}
    return RoomRecord(index=0, name=f"plan-{r.name}", kind="plan", length_m=r.length_m,
                      width_m=r.width_m, ceiling_m=r.ceiling_m,
                      wall_reflectance=r.wall_reflectance,
                      ceiling_reflectance=r.ceiling_reflectance,
                      floor={"kind": "diffuse", "reflectance": r.floor_reflectance,
                             "roughness": 0.3, "tiles": 8},
                      boxes=(), openings=(), emitters=emitters, camera=setup.name,
                      width_px=setup.camera.width, plan_hz=plan, plan_safe=True,
                      plan_conflicts=(), channel_hz={}, seed=0)


def simulate(model: Model, setup, world_from_camera, positions_m, frequencies_hz, *,
             seed: int, spp: int = SPP, max_depth: int = MAX_DEPTH, refine: bool = True,
             isp: str | None = None) -> dict:
    """Render one pose and run the chain (see the module doc): ``{ids, method, error_m}``;
    ``isp`` names a phone ISP (:data:`vlcsim.isp.ISP_PRESETS`) whose JPEG the detector reads
    (``None``: the sensor's image)."""
    from vlcsim.chain import (
        REFINE_ITERATIONS,
        process_frame,
        refine_hidden_edges,
        solve_refined_pose,
    )
    from vlcsim.population.rooms import View, load_room
    from vlcsim.positioning.geometry import project_points
    from vlcsim.positioning.static import solve_pose_from_detections
    from vlcsim.render import render

    pose = np.asarray(world_from_camera, float)
    room = planned_room(model, positions_m, frequencies_hz, setup)
    view = View(room=0, index=0, world_from_camera=tuple(map(tuple, pose)), portrait=False,
                tilt_deg=0.0, images=(), render_seed=int(seed))
    scene = load_room(room, view, spp=spp, max_depth=max_depth)
    frame = render(scene, spp=spp, seed=int(seed), exposure_s=setup.exposure_s)
    # the detector is told the channels (one candidate per frequency); a detected channel names
    # the LED of that channel whose image (from the prior: the true pose) lies nearest
    mapped = {led.led_id: led for led in scene.leds if led.centre_m is not None}
    channels: dict = {}
    for led in scene.leds:
        channels.setdefault(float(led.waveform.frequency_hz), []).append(led)
    waveforms = {f"C{k}": leds[0].waveform for k, leds in enumerate(channels.values())}
    members = {f"C{k}": leds for k, leds in enumerate(channels.values())}
    settings = None
    if isp is not None:
        from vlcsim.isp import get_isp

        settings = get_isp(isp)
    result = process_frame(frame.radiance, camera=scene.camera, exposure_s=setup.exposure_s,
                           waveforms=waveforms, iso=setup.iso, seed=int(seed) + 1,
                           world_from_camera=pose, solve_pose=False, isp=settings,
                           detect_options={"outlines": {k: "disk" for k in waveforms}})
    cam = scene.camera
    names = [d.led_id for d in result.detections]
    unique = []
    for d in result.detections:
        x0, y0, x1, y1 = d.bbox_px
        if names.count(d.led_id) != 1 or x0 <= 1 or y0 <= 1 or x1 >= cam.width - 2 \
                or y1 >= cam.height - 2:
            continue   # a channel seen twice is ambiguous; a blob cut by the frame is biased
        leds = members[d.led_id]
        px, _ = project_points(np.array([led.centre_m for led in leds]), pose, cam, lens=False)
        led = leds[int(np.argmin(np.hypot(*(px - np.asarray(d.centroid_px)).T)))]
        unique.append(replace(d, led_id=led.led_id))
    found = tuple(sorted(d.led_id for d in unique))
    if len(unique) >= 3:
        gravity = pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        method = "pnp"
        try:
            fix, _ = solve_refined_pose(unique, mapped, scene.camera, gravity=gravity)
        except ValueError:   # no PnP candidate passes the solver's plausibility test
            return {"ids": found, "method": method, "error_m": None,
                    "centroids_px": {d.led_id: list(map(float, d.centroid_px)) for d in unique}}
    elif unique:
        positions = {k: led.centre_m for k, led in mapped.items()}
        centroids = [(d.led_id, d.centroid_px) for d in unique]
        kw = {"world_from_camera_rotation": pose[:3, :3], "height_m": float(pose[2, 3])}
        fix = solve_pose_from_detections(centroids, positions, scene.camera, **kw)
        if refine:   # hidden readout edges placed from the LED's projected size, as the chain's
            for _ in range(REFINE_ITERATIONS):
                placed = refine_hidden_edges(unique, mapped, fix.world_from_camera, scene.camera)
                if not placed:
                    break
                fix = solve_pose_from_detections([(i, placed.get(i, c)) for i, c in centroids],
                                                 positions, scene.camera, **kw)
        method = "ekf"
    else:
        return {"ids": found, "method": "none", "error_m": None}
    return {"ids": found, "method": method,
            "error_m": float(np.linalg.norm(fix.position_m - pose[:3, 3]))}


def rendered_check(model: Model, poses: Poses, evaluation, positions_m, frequencies_hz, *,
                   per_camera: int, seed: int, spp: int = SPP, isp: str | None = None,
                   progress=None) -> dict:
    """Check the prediction at ``per_camera`` poses per camera (see the module doc):
    ``{"checked_points": […], "prediction_agreement": {…}}``."""
    setups = {s.name: s for s in model.setups}
    points = []
    for n, (name, (i, j)) in enumerate(pick_points(model, evaluation, per_camera=per_camera,
                                                    seed=seed)):
        s = setups[name]
        pose = poses.world_from_camera[i, j]
        pred = model.predict(s, pose, positions_m, frequencies_hz)
        t = time.perf_counter()
        sim = simulate(model, s, pose, positions_m, frequencies_hz, seed=int(seed) + 101 * n,
                       spp=spp, isp=isp)
        points.append(CheckedPoint(
            camera=name, index=(i, j), position_m=tuple(float(v) for v in pose[:3, 3]),
            predicted_ids=tuple(f"T{k}" for k in np.flatnonzero(pred.decodable)),
            predicted_method=pred.method,
            predicted_error_m=None if not math.isfinite(pred.error_m) else pred.error_m,
            predicted_frame_error_m=(None if not math.isfinite(pred.frame_error_m)
                                     else pred.frame_error_m),
            simulated_ids=sim["ids"], simulated_method=sim["method"],
            simulated_error_m=sim["error_m"], seconds=time.perf_counter() - t))
        if progress is not None:
            p = points[-1]
            progress(f"  check {n + 1}: {name} at ({p.position_m[0]:.2f}, {p.position_m[1]:.2f},"
                     f" {p.position_m[2]:.2f}) m: predicted {p.predicted_method} "
                     f"{list(p.predicted_ids)}, simulated {p.simulated_method} "
                     f"{list(p.simulated_ids)} ({p.seconds:.1f} s)")
    return {"checked_points": [p.to_dict() for p in points],
            "prediction_agreement": agreement(points)}


def _p90(values) -> float | None:
    return float(np.percentile(values, 90)) if len(values) else None


def agreement(points) -> dict:
    """``decode_agreement_fraction``, ``p90_error_ratio`` and their counts (see the module doc)."""
    if not points:
        return {"points": 0, "decode_agreement_fraction": None, "p90_error_ratio": None}
    both = [p for p in points if p.predicted_frame_error_m is not None
            and p.simulated_error_m is not None and p.agree]
    pnp = [p for p in both if p.predicted_method == "pnp"]

    def ratio(ps):
        if not ps:
            return None
        pred = _p90([p.predicted_frame_error_m for p in ps])
        return _p90([p.simulated_error_m for p in ps]) / pred if pred else None

    tags_pred = sum(len(p.predicted_ids) for p in points)
    tags_same = sum(len(set(p.predicted_ids) & set(p.simulated_ids)) for p in points)
    tags_sim = sum(len(p.simulated_ids) for p in points)
    return {"points": len(points),
            "decode_agreement_fraction": float(np.mean([p.agree for p in points])),
            "p90_error_ratio": ratio(both), "fix_points": len(both),
            "predicted_p90_error_m": _p90([p.predicted_frame_error_m for p in both]),
            "simulated_p90_error_m": _p90([p.simulated_error_m for p in both]),
            "p90_error_ratio_pnp": ratio(pnp), "pnp_points": len(pnp),
            "tags_predicted": tags_pred, "tags_simulated": tags_sim, "tags_both": tags_same,
            "methods": {m: sum(p.predicted_method == m for p in points) for m in METHODS}}
