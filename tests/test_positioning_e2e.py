"""End to end: rendered office frame → sensor → detector → PnP within millimetres of the truth."""

import importlib.util
import sys
from pathlib import Path


def test_office_frame_pose_from_detected_leds():
    path = Path(__file__).resolve().parents[1] / "experiments" / "end_to_end.py"
    spec = importlib.util.spec_from_file_location("end_to_end", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["end_to_end"] = module
    spec.loader.exec_module(module)
    res = module.run(width=480, spp=4, seed=1, nd_factor=0.1)
    assert res["leds_detected"] == 4 and res["method"] == "ippe"
    assert all(r["centroid_error_px"] < 0.5 for r in res["detections"])
    # 0.14 px centroid errors at ~400 px focal length and 1.8 m: a few mm, not centimetres.
    assert res["position_error_m"] < 0.01
    assert res["orientation_error_rad"] < 0.002
