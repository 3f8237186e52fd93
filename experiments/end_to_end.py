"""End to end on rendered frames: office scene → sensor → detector → PnP, against the scene's
ground-truth camera pose.

Renders the bundled ``office`` scene (four tagged ceiling panels in view), turns the radiance into
an 8-bit image with the sensor model, detects the LED ids and centroids by their tag frequencies,
and solves the camera pose with :func:`vlcsim.positioning.static.solve_pose_from_detections`
(IPPE for the coplanar panels, gravity from the true pose as the accelerometer would give it).
The panels saturate the default ISO at 1/1000 s, so the radiance is dimmed by ``--nd-factor``
(a neutral-density filter) before the sensor.

    .venv/bin/python experiments/end_to_end.py [--quick] [--json]
"""

from __future__ import annotations

import argparse

import numpy as np

from vlcsim.camera import get_preset
from vlcsim.io import print_json


def run(*, width: int, spp: int, seed: int, nd_factor: float) -> dict:
    """Render, detect, solve (:func:`vlcsim.chain.run_chain`); the errors and the per-LED table."""
    from vlcsim.chain import run_chain

    camera = get_preset("iphone6").scaled(width)
    res = run_chain("office", camera=camera, exposure_s=camera.exposure_s, spp=spp, seed=seed,
                    radiance_scale=nd_factor)
    truth = res.true_world_from_camera
    leds = {led["id"]: np.array(led["centre_m"]) for led in res.frame.metadata["leds"]}
    inv = np.linalg.inv(truth)
    rows = []
    for d in res.detections:
        pc = inv[:3, :3] @ leds[d.led_id] + inv[:3, 3]
        expected = camera.camera_matrix @ (pc / pc[2])
        rows.append({"led_id": d.led_id, "snr_db": d.snr_db, "centroid_px": list(d.centroid_px),
                     "centroid_error_px": float(np.hypot(*(np.array(d.centroid_px)
                                                           - expected[:2])))})
    pose = res.pose
    return {"width": camera.width, "height": camera.height, "spp": spp,
            "leds_in_scene": len(leds), "leds_detected": len(res.detections),
            "method": pose.method if pose else None, "position_error_m": res.position_error_m,
            "orientation_error_rad": res.orientation_error_rad,
            "reprojection_rms_px": pose.reprojection_rms_px if pose else None,
            "true_position_m": truth[:3, 3].tolist(),
            "estimated_position_m": pose.position_m.tolist() if pose else None,
            "detections": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller frame and fewer samples")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--spp", type=int, default=None)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--nd-factor", type=float, default=0.1)
    args = parser.parse_args()
    width = args.width or (480 if args.quick else 960)
    spp = args.spp or (4 if args.quick else 16)
    res = run(width=width, spp=spp, seed=args.seed, nd_factor=args.nd_factor)
    print(f"office, {res['width']}×{res['height']}, {res['spp']} spp: "
          f"{res['leds_detected']}/{res['leds_in_scene']} LEDs detected, {res['method']}")
    print(f"{'LED':>4s}{'SNR dB':>9s}{'centroid err px':>17s}")
    for r in res["detections"]:
        print(f"{r['led_id']:>4s}{r['snr_db']:9.1f}{r['centroid_error_px']:17.3f}")
    print(f"position error {res['position_error_m'] * 1000:.2f} mm, orientation error "
          f"{res['orientation_error_rad'] * 1000:.3f} mrad, reprojection RMS "
          f"{res['reprojection_rms_px']:.3f} px")
    if args.json:
        print_json(res)


if __name__ == "__main__":
    main()
