"""The planner's run (``vlcsim plan``): room → phones → channel plan → layout (given, the room's,
or optimised beside the regular grid) → evaluation → rendered check → the ``vlcsim-plan``
document (``plan.json``) and its maps."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from vlcsim.errors import ParameterError, check_choice, check_int, check_positive
from vlcsim.plan.channels import plan_channels, plan_report
from vlcsim.plan.check import rendered_check
from vlcsim.plan.model import (
    DEFAULT_PLAN_ROWS,
    HandHeld,
    LedModel,
    Model,
    camera_setup,
    check_cameras,
    draw_poses,
)
from vlcsim.plan.optimise import OBJECTIVES, Mounting, optimise, plan_layout, snap
from vlcsim.plan.room import check_layout, parse_room, read_layout, regular_grid

FORMAT, VERSION = "vlcsim-plan", 1
#: The planner's image width (px) at which :data:`~vlcsim.plan.model.DEFAULT_PLAN_ROWS` holds.
REFERENCE_WIDTH_PX = 640


@dataclass(frozen=True)
class PlanSettings:
    """What ``vlcsim plan`` was asked (units in the names; see ``docs/plan.md``)."""

    room: str
    cameras: str
    leds: int | None = None
    layout: str | None = None
    width_px: int = 640
    exposure_range_s: tuple = (5e-5, 2e-4)
    iso: float | None = None
    grid_step_m: float = 0.5
    poses_per_point: int = 8
    seed: int = 0
    target_error_m: float = 0.1
    objective: str = "coverage"
    mount_grid_m: float = 0.1
    mount_margin_m: float = 0.3
    max_evaluations: int = 200
    check_points: int = 3
    spp: int = 4
    check_isp: str | None = "neutral"
    plan_rows: int | None = None
    led_diameter_m: float = 0.6
    led_intensity_cd: float | None = None   # default: the 0.6 m disc's luminance kept
    hand: HandHeld = field(default_factory=HandHeld)

    @property
    def rows(self) -> int:
        """Rows of the smallest decodable blob: :data:`DEFAULT_PLAN_ROWS` scaled to the width."""
        if self.plan_rows is not None:
            return check_int("plan_rows", self.plan_rows, 8, 4096)
        return max(8, round(DEFAULT_PLAN_ROWS * self.width_px / REFERENCE_WIDTH_PX))


def finite(obj):
    """``obj`` with every non-finite float replaced by ``None`` (JSON has no infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, np.generic):
        return finite(obj.item())
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist())
    return obj


def _summary(ev) -> dict:
    return {"coverage_fraction": ev.summary["coverage_fraction"],
            "p90_position_error_m": ev.summary["p90_position_error_m"],
            "per_camera": ev.summary["per_camera"]}


def run_plan(s: PlanSettings, *, progress=None) -> tuple[dict, dict]:
    """Run the planner; returns ``(document, artefacts)`` where artefacts hold what the maps
    need (room, poses, evaluation, positions, frequencies)."""
    say = progress or (lambda *_: None)
    t0 = time.perf_counter()
    check_positive("target_error_m", s.target_error_m, "m")
    check_choice("objective", s.objective, OBJECTIVES)
    if s.leds is not None and s.layout is not None:
        raise ParameterError("leds", s.leds, "either --leds or --layout, not both")
    room = parse_room(s.room)
    if s.layout is None and s.leds is None and not room.layout_m:
        raise ParameterError("leds", None, f"--leds N or --layout FILE for room '{room.name}' "
                             "(a size has no layout of its own)")
    base = LedModel()
    intensity = (base.intensity_cd * (s.led_diameter_m / base.diameter_m) ** 2
                 if s.led_intensity_cd is None else s.led_intensity_cd)
    led = LedModel(diameter_m=s.led_diameter_m, intensity_cd=intensity)
    if s.check_isp is not None:
        from vlcsim.isp import get_isp

        get_isp(s.check_isp)
    setups = [camera_setup(c, width_px=s.width_px, exposure_range_s=s.exposure_range_s, led=led,
                           iso=s.iso) for c in check_cameras(s.cameras)]
    rows = s.rows
    channels = plan_channels(setups, plan_rows=rows)
    say(f"{room.name}: {room.length_m:g} × {room.width_m:g} × {room.ceiling_m:g} m; channels "
        f"{', '.join(f'{f:g}' for f in channels)} Hz (safe for {s.cameras} at {rows}-row blobs)")
    model = Model(room, setups, led=led, plan_rows=rows)
    poses = draw_poses(room, grid_step_m=s.grid_step_m, poses_per_point=s.poses_per_point,
                       seed=s.seed, hand=s.hand)
    mounting = Mounting(grid_step_m=s.mount_grid_m, margin_m=s.mount_margin_m)
    optimisation = None
    if s.layout is not None:
        positions, source = read_layout(s.layout, room), "layout file"
        freqs, channel_of, ev = plan_layout(model, poses, positions, channels,
                                            target_error_m=s.target_error_m)
    elif s.leds is not None:
        n = check_int("leds", s.leds, 1, 1000)
        grid = regular_grid(room, n)
        _, grid_channels, grid_ev = plan_layout(model, poses, grid, channels,
                                                target_error_m=s.target_error_m)
        say(f"regular grid of {n}: coverage {grid_ev.summary['coverage_fraction']:.3f}, "
            f"p90 {grid_ev.summary['p90_position_error_m']:.3f} m; optimising …")
        t = time.perf_counter()
        res = optimise(model, poses, n, channels, mounting=mounting, objective=s.objective,
                       target_error_m=s.target_error_m, max_evaluations=s.max_evaluations,
                       seed=s.seed, progress=say)
        positions, source = res.positions_m, "optimised"
        freqs, channel_of, ev = plan_layout(model, poses, positions, channels,
                                            target_error_m=s.target_error_m,
                                            channel_of=res.channel_of)
        held = draw_poses(room, grid_step_m=s.grid_step_m, poses_per_point=s.poses_per_point,
                          seed=s.seed + 1, hand=s.hand)
        held_grid = plan_layout(model, held, grid, channels, target_error_m=s.target_error_m,
                                channel_of=grid_channels)[2]
        held_opt = plan_layout(model, held, positions, channels,
                               target_error_m=s.target_error_m, channel_of=channel_of)[2]
        snapped = snap(grid, res.sites)
        optimisation = {
            "leds": n, "method": "coordinate descent over the mounting sites",
            "objective": s.objective, "target_error_m": s.target_error_m,
            "mounting": mounting.to_dict(), "sites": len(res.sites),
            "evaluations": res.evaluations, "moves": len(res.moves),
            "seconds": time.perf_counter() - t,
            "regular_grid": {**_summary(grid_ev),
                             "positions_m": grid.tolist()},
            "regular_grid_on_sites": {**_summary(plan_layout(
                model, poses, res.sites[snapped], channels, target_error_m=s.target_error_m)[2])},
            "optimised": _summary(ev),
            "held_out": {"seed": s.seed + 1, "regular_grid": _summary(held_grid),
                         "optimised": _summary(held_opt)},
            "beats_regular_grid": bool(_better(ev, grid_ev, s.objective)),
        }
    else:
        positions, source = check_layout(room.layout_m, room, name="room"), "room"
        freqs, channel_of, ev = plan_layout(model, poses, positions, channels,
                                            target_error_m=s.target_error_m)
    say(f"layout ({source}, {len(positions)} LEDs): coverage {ev.summary['coverage_fraction']:.3f}"
        f" at {s.target_error_m:g} m, p90 {ev.summary['p90_position_error_m']:.3f} m")
    check = rendered_check(model, poses, ev, positions, freqs, per_camera=s.check_points,
                           seed=s.seed, spp=s.spp, isp=s.check_isp, progress=say) if s.check_points else {
        "checked_points": [], "prediction_agreement": {"points": 0,
                                                       "decode_agreement_fraction": None,
                                                       "p90_error_ratio": None}}
    leds = [{"id": f"T{i}", "position_m": [float(v) for v in p], "frequency_hz": float(f),
             "channel": int(c)} for i, (p, f, c) in enumerate(zip(positions, freqs, channel_of,
                                                                 strict=True))]
    from vlcsim.folders import provenance

    doc = {"format": FORMAT, "version": VERSION, "room": room.to_dict(),
           "cameras": [x.to_dict() for x in setups], "hand_held": s.hand.to_dict(),
           "led": {"diameter_m": led.diameter_m, "intensity_cd": led.intensity_cd,
                   "duty": led.duty, "core_radiance_w_sr_m2": led.radiance},
           "sampling": {"grid_step_m": s.grid_step_m, "floor_points": len(poses.points_m),
                        "poses_per_point": s.poses_per_point, "seed": s.seed},
           "decode_rule": {"min_rows": model.min_rows, "min_periods": 2.5, "min_snr_db": 14.0,
                           "plan_rows": rows},
           "target_error_m": s.target_error_m, "layout_source": source,
           "plan": {"channels_hz": channels, "leds": leds,
                    "check": plan_report(setups, channels, plan_rows=rows)},
           "coverage_fraction": ev.summary["coverage_fraction"],
           "p90_position_error_m": ev.summary["p90_position_error_m"],
           "p90_position_error_with_fix_m": ev.summary["p90_position_error_with_fix_m"],
           "fix_fraction": ev.summary["fix_fraction"],
           "per_camera": ev.summary["per_camera"],
           "optimisation": optimisation,
           "checked_points": check["checked_points"],
           "prediction_agreement": check["prediction_agreement"],
           "seconds": time.perf_counter() - t0, "provenance": provenance()}
    return finite(doc), {"room": room, "poses": poses, "evaluation": ev, "positions": positions,
                         "frequencies": freqs}


def _better(a, b, objective: str) -> bool:
    from vlcsim.plan.optimise import objective_key

    return objective_key(a.summary, objective) > objective_key(b.summary, objective)
