"""Locating a photo against an LED map: maps, every equally good pose, the CLI, a real photo."""

import json
from pathlib import Path

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.errors import ParameterError
from vlcsim.positioning.locate import load_map, locate, reprojection_rms, rotation_from_gravity

ROOT = Path(__file__).resolve().parents[2]
RIG_MAP = ROOT / "experiments" / "luxapose_rig_map.toml"
REAL = ROOT.parent / "shared" / "real" / "luxapose"
CAM = get_preset("iphone6").scaled(640)
CEILING = {"A": (1.4, 1.4, 2.99), "B": (2.6, 1.4, 2.99), "C": (2.6, 2.6, 2.99),
           "D": (1.4, 2.6, 2.99)}


def _looking_up(centre, tilt_deg=(0.0, 0.0)):
    """world_from_camera looking up (image y = world −y), tilted about camera x then y."""
    pose = np.eye(4)
    pose[:3, :3] = np.diag([-1.0, -1.0, 1.0])
    for axis, deg in zip((0, 1), tilt_deg, strict=True):
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        r = np.eye(3)
        i, j = [k for k in range(3) if k != axis]
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        pose[:3, :3] = pose[:3, :3] @ r
    pose[:3, 3] = centre
    return pose


def _project(pose, ids):
    cfw = np.linalg.inv(pose)
    out = []
    for k in ids:
        p = cfw @ np.r_[CEILING[k], 1.0]
        uv = CAM.camera_matrix @ p[:3]
        out.append((k, (uv[0] / uv[2], uv[1] / uv[2])))
    return out


def test_the_rig_map_and_bad_maps(tmp_path):
    leds = load_map(RIG_MAP)
    assert [m.frequency_hz for m in leds] == [2000.0, 2500.0, 3000.0, 3500.0, 4000.0]
    w, length = 28 * 0.0254, 29 * 0.0254
    assert leds[0].position_m == pytest.approx((w / 2, length / 2, 2.46))
    assert leds[2].position_m == pytest.approx((-w / 2, -length / 2, 2.46))
    bad = tmp_path / "bad.toml"
    for text, match in [("", "map"), ('[[led]]\nid = "a"\nfrequency_hz = 1\n', "led"),
                        ('[[led]]\nid = "a"\nfrequency_hz = 1\nposition_m = [1, 2]\n', "position_m"),
                        ('[[led]]\nid = "a"\nfrequency_hz = -1\nposition_m = [1, 2, 3]\n',
                         "frequency_hz")]:
        bad.write_text(text)
        with pytest.raises(ParameterError, match=match):
            load_map(bad)


def test_exact_views_give_the_pose_and_every_equally_good_solution():
    truth = _looking_up((2.1, 1.9, 1.25), (4.0, -3.0))
    four = locate(_project(truth, "ABCD"), CEILING, CAM)
    np.testing.assert_allclose(four.best.world_from_camera, truth, atol=1e-7)
    # Three LEDs: P3P's solutions all reproject exactly; the true one is among them.
    three = locate(_project(truth, "ABC"), CEILING, CAM)
    assert len(three.solutions) >= 2 and three.method == "pnp"
    assert all(s.reprojection_rms_px < 1e-6 for s in three.solutions)
    assert min(np.linalg.norm(s.position_m - truth[:3, 3]) for s in three.solutions) < 1e-7
    # Gravity (world up in the camera frame) puts the true one first.
    up = truth[:3, :3].T @ [0.0, 0.0, 1.0]
    first = locate(_project(truth, "ABC"), CEILING, CAM, gravity=9.8 * up).best
    np.testing.assert_allclose(first.position_m, truth[:3, 3], atol=1e-7)
    # Two LEDs and gravity: the heading search; one LED with gravity, heading and height.
    two = locate(_project(truth, "AC"), CEILING, CAM, gravity=up)
    assert min(np.linalg.norm(s.position_m - truth[:3, 3]) for s in two.solutions) < 1e-6
    x = truth[:3, 0]
    yaw = np.degrees(np.arctan2(x[1], x[0]))
    rot = rotation_from_gravity(up, np.radians(yaw))
    np.testing.assert_allclose(rot, truth[:3, :3], atol=1e-12)
    one = locate(_project(truth, "B"), CEILING, CAM, gravity=up, yaw_deg=yaw, height_m=1.25)
    np.testing.assert_allclose(one.best.position_m, truth[:3, 3], atol=1e-9)
    with pytest.raises(ParameterError, match="height_m"):
        locate(_project(truth, "B"), CEILING, CAM, gravity=up, yaw_deg=yaw)
    assert reprojection_rms(truth, [c for _, c in _project(truth, "AB")],
                            [CEILING["A"], CEILING["B"]], CAM) < 1e-9


def test_locate_on_a_rendered_office_frame(tmp_path, capsys):
    pytest.importorskip("mitsuba")
    from vlcsim.io import write_png
    from vlcsim.render import render
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor
    from vlcsim.waveforms import Square

    scene = load_scene("office", camera=CAM, spp=4)
    plan = {"A": 1450.0, "B": 3600.0, "C": 5050.0, "D": 6500.0}  # safe for 90-row panels
    waves = {k: Square(f, phase_rad=0.5 * i) for i, (k, f) in enumerate(plan.items())}
    frame = render(scene, exposure_s=1e-4, waveforms=waves, seed=1)
    img = apply_sensor(frame.radiance, camera=CAM, exposure_s=1e-4, seed=2).image
    path = tmp_path / "office.png"
    write_png(path, img)
    lines = ["[[led]]\n" + f'id = "{k}"\nfrequency_hz = {plan[k]}\nposition_m = {list(p)}\n'
             for k, p in CEILING.items()]
    full, three = tmp_path / "office.toml", tmp_path / "three.toml"
    full.write_text("\n".join(lines))
    three.write_text("\n".join(lines[:3]))
    truth = scene.world_from_camera
    assert main(["locate", str(path), "--camera", "iphone6", "--map", str(full), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert sorted(out["leds"], key=lambda d: d["id"])[0]["id"] == "A" and len(out["leds"]) == 4
    # Centroids within 0.15 px across the readout axis and 1.4 px along it (a square panel's end
    # hidden in a dark band, docs/detect.md) tilt PnP's pose by 0.4°, which the planar target
    # trades for 13 mm of lateral shift at 1.8 m: the tilt–shift coupling of a narrow view.
    err = np.linalg.norm(np.subtract(out["position_m"], truth[:3, 3]))
    assert err < 0.02
    assert np.allclose(out["world_from_camera"], out["solutions"][0]["world_from_camera"])
    # With gravity (the true up) and two LEDs the tilt is known: within a few mm (3.5 mm here).
    up = truth[:3, :3].T @ [0.0, 0.0, 1.0]
    two = tmp_path / "two.toml"
    two.write_text("\n".join(lines[::2]))
    assert main(["locate", str(path), "--camera", "iphone6", "--map", str(two), "--gravity",
                 ",".join(map(str, up)), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.linalg.norm(np.subtract(out["position_m"], truth[:3, 3])) < 0.005
    # Three LEDs: every P3P solution is reported (each with the same keys), the true one among them.
    assert main(["locate", str(path), "--camera", "iphone6", "--map", str(three), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["solutions"]) >= 2
    assert all(set(s) == {"world_from_camera", "position_m", "reprojection_rms_px"}
               for s in out["solutions"])
    assert min(np.linalg.norm(np.subtract(s["position_m"], truth[:3, 3]))
               for s in out["solutions"]) < 0.02


def test_cli_errors_are_one_line(tmp_path, capsys):
    from vlcsim.io import write_png
    img = tmp_path / "dark.png"
    write_png(img, np.zeros((480, 640, 3), np.uint8))
    assert main(["locate", str(img), "--camera", "iphone6", "--map", str(RIG_MAP)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vlcsim locate: error: image=" in err
    assert main(["locate", str(img), "--camera", "iphone6", "--map", str(RIG_MAP),
                 "--gravity", "1,2"]) == 2
    assert "--gravity='1,2': expected three" in capsys.readouterr().err


@pytest.mark.skipif(not REAL.is_dir(), reason="real photos not available")
def test_locate_a_real_rig_photo(capsys):
    assert main(["locate", str(REAL / "small_blob.jpg"), "--camera", "lumia1020", "--map",
                 str(RIG_MAP), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["leds"]) == 5
    np.testing.assert_allclose(out["position_m"], [0.72, 0.72, 1.77], atol=0.02)
