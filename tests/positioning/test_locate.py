"""Locating a photo against an LED map: maps, every equally good pose, the CLI, a real photo."""

import json
from pathlib import Path

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.errors import ParameterError
from vlcsim.positioning.locate import load_map, locate, reprojection_rms, rotation_from_gravity
from vlcsim.positioning.uncertainty import FLOOR_PER_DIAMETER, FLOOR_PX, centroid_sigma_px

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
    assert all(set(s) >= {"world_from_camera", "position_m", "reprojection_rms_px",
                          "position_covariance_m2", "position_sigma_m", "centroid_sigma_px"}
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


@pytest.mark.slow
@pytest.mark.skipif(not REAL.is_dir(), reason="real photos not available")
def test_locate_a_real_rig_photo(capsys):
    assert main(["locate", str(REAL / "small_blob.jpg"), "--camera", "lumia1020", "--map",
                 str(RIG_MAP), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["leds"]) == 5
    np.testing.assert_allclose(out["position_m"], [0.72, 0.72, 1.77], atol=0.02)


def _nearest(located, position):
    return min(located.solutions, key=lambda s: np.linalg.norm(s.position_m - position))


@pytest.mark.parametrize("sigma", [0.5, {"A": (0.3, 1.5), "B": (0.5, 0.5), "C": (1.2, 0.4),
                                         "D": (0.2, 0.9)}])
def test_the_position_covariance_matches_the_scatter_of_noisy_fixes(sigma):
    """Monte Carlo: 300 draws of Gaussian centroid noise at σ (one for all, or per LED and axis);
    the mean NEES of the fixes against each fix's own covariance is χ²₃'s mean, 3, within the
    99% interval of a mean of 300 (χ²₉₀₀/300: [2.64, 3.37]), and the scatter's covariance
    matches the reported one per axis (variance ratio within 25%: 8% is one σ of 300 draws)."""
    truth = _looking_up((2.1, 1.9, 1.25), (4.0, -3.0))
    up = truth[:3, :3].T @ [0.0, 0.0, 1.0]
    exact = _project(truth, "ABCD")
    s = np.array([sigma[k] if isinstance(sigma, dict) else (sigma, sigma) for k in "ABCD"])
    rng = np.random.default_rng(7)
    errors, nees, covs = [], [], []
    for _ in range(300):
        noisy = [(k, np.add(c, rng.normal(0.0, s[i]))) for i, (k, c) in enumerate(exact)]
        fix = locate(noisy, CEILING, CAM, gravity=up, centroid_sigma_px=sigma).best
        err = fix.position_m - truth[:3, 3]
        # The centroids' own covariance: noise at the stated σ leaves χ²/dof ~ 1, and the
        # draws where it exceeds 1 by chance scale theirs (see the next test).
        cov = np.asarray(fix.position_covariance_m2) / fix.covariance_scale
        errors.append(err)
        covs.append(cov)
        nees.append(err @ np.linalg.solve(cov, err))
    assert 2.64 <= np.mean(nees) <= 3.37
    ratio = np.diag(np.cov(np.array(errors).T)) / np.diag(np.mean(covs, axis=0))
    assert np.all((ratio > 0.75) & (ratio < 1.25)), ratio


def test_residuals_beyond_the_sigma_scale_the_covariance():
    # Centroids 4× noisier than the σ given: χ²/dof ≈ 16, and the covariance is scaled by it,
    # so the fixes' scatter is covered instead of 16× too tight. With few degrees of freedom
    # the scale is itself uncertain (NEES/3 ~ F(3, dof), heavy-tailed): the median is tested.
    truth = _looking_up((2.1, 1.9, 1.25), (4.0, -3.0))
    up = truth[:3, :3].T @ [0.0, 0.0, 1.0]
    exact = _project(truth, "ABCD")
    rng = np.random.default_rng(11)
    nees, scales = [], []
    for _ in range(200):
        noisy = [(k, np.add(c, rng.normal(0.0, 2.0, 2))) for k, c in exact]
        fix = locate(noisy, CEILING, CAM, gravity=up, centroid_sigma_px=0.5).best
        err = fix.position_m - truth[:3, 3]
        nees.append(err @ np.linalg.solve(fix.position_covariance_m2, err))
        scales.append(fix.covariance_scale)
    assert 8 < np.median(scales) < 24
    assert 2.0 < np.median(nees) < 5.5
    unscaled = np.array(nees) * np.array(scales)
    assert np.median(unscaled) > 30


def _fd_covariance(detections, sigma, pick, **kwargs):
    """Covariance of the fix from the derivative of the re-solved position w.r.t. each image
    coordinate (central differences through locate itself, the solution nearest ``pick``)."""
    h = 1e-2
    cols = []
    for i in range(len(detections)):
        for axis in (0, 1):
            pos = []
            for sign in (1, -1):
                moved = [(k, np.array(c, dtype=float)) for k, c in detections]
                moved[i][1][axis] += sign * h
                pos.append(_nearest(locate(moved, CEILING, CAM, **kwargs), pick).position_m)
            cols.append((pos[0] - pos[1]) / (2 * h))
    d = np.array(cols).T
    return d @ np.diag(np.repeat(np.square(sigma), 2)) @ d.T


@pytest.mark.parametrize("ids", ["ABC", "AC", "B"])
def test_each_methods_covariance_is_the_solvers_own_derivative(ids):
    """P3P (three LEDs, two exact solutions: each its own covariance), two LEDs + gravity (the
    tilt held fixed) and one LED + gravity, yaw and height (tilt, yaw, height held fixed: no
    variance in z): the reported covariance is that of re-solving with moved centroids."""
    truth = _looking_up((2.1, 1.9, 1.25), (4.0, -3.0))
    up = truth[:3, :3].T @ [0.0, 0.0, 1.0]
    x = truth[:3, 0]
    kwargs = {"gravity": up}
    if ids == "B":
        kwargs.update(yaw_deg=np.degrees(np.arctan2(x[1], x[0])), height_m=1.25)
    sigma = {"A": 0.4, "B": 0.8, "C": 1.5}
    dets = _project(truth, ids)
    located = locate(dets, CEILING, CAM, centroid_sigma_px=sigma, **kwargs)
    for sol in located.solutions:
        expected = _fd_covariance(dets, [sigma[k] for k in ids], sol.position_m, **kwargs)
        np.testing.assert_allclose(sol.position_covariance_m2, expected, rtol=2e-3,
                                   atol=1e-3 * np.abs(expected).max())
        np.testing.assert_allclose(sol.position_sigma_m, np.sqrt(np.diag(expected)), rtol=2e-3,
                                   atol=1e-9)
        assert sol.reprojection_dof == 0 and sol.reprojection_chi2 < 1e-8
    if ids == "B":
        assert located.best.position_sigma_m[2] == 0.0
    if ids == "ABC":
        assert len(located.solutions) >= 2


def test_centroid_sigma_from_the_detection():
    """The floor on both axes; a hidden readout end adds w/√12 along the readout axis only; an
    ellipse's centroid keeps the floor; a frame-wide region is uniform over its box."""
    from vlcsim.detect import Detection

    area = 2000
    floor = np.hypot(FLOOR_PX, FLOOR_PER_DIAMETER * np.sqrt(4 * area / np.pi))
    base = {"led_id": "A", "frequency_hz": 2000.0, "peak_frequency_hz": 2000.0, "snr_db": 30.0,
            "centroid_px": (100.0, 200.0), "bbox_px": (70, 150, 130, 250), "area_px": area,
            "samples": 100}
    hard = Detection(**base, readout_axis=0, readout_edges_px=((160.0, 160.0), (240.0, 240.0)))
    assert centroid_sigma_px(hard) == pytest.approx((floor, floor))
    hidden = Detection(**base, readout_axis=0, readout_edges_px=((148.0, 160.0), (240.0, 246.0)),
                       readout_edges_hidden=(True, True))
    assert centroid_sigma_px(hidden) == pytest.approx(
        (floor, np.sqrt(floor ** 2 + 12.0 ** 2 / 12 + 6.0 ** 2 / 12)))
    portrait = Detection(**base, readout_axis=1, readout_edges_px=((148.0, 160.0), (240, 240)),
                         readout_edges_hidden=(True, False))
    assert centroid_sigma_px(portrait) == pytest.approx((np.sqrt(floor ** 2 + 12.0), floor))
    ellipse = Detection(**{**base, "centroid_px": (100.0, 200.0)}, readout_axis=0,
                        readout_edges_px=((148.0, 160.0), (240.0, 246.0)),
                        readout_edges_hidden=(True, True), centroid_method="ellipse")
    assert centroid_sigma_px(ellipse) == pytest.approx((floor, floor))
    frame = Detection(**base, readout_axis=0, centroid_method="frame")
    assert centroid_sigma_px(frame) == pytest.approx((60 / np.sqrt(12), 100 / np.sqrt(12)))


def test_bad_centroid_sigma_is_one_line():
    dets = _project(_looking_up((2.1, 1.9, 1.25), (4.0, -3.0)), "ABCD")
    for bad, match in [(-1.0, "finite σ values > 0"), (float("nan"), "finite σ values > 0"),
                       ({"A": 1.0}, "no entry for LED 'B'"), ((1.0, 2.0, 3.0), "one number"),
                       ("wide", "one number")]:
        with pytest.raises(ParameterError, match=match) as err:
            locate(dets, CEILING, CAM, centroid_sigma_px=bad)
        assert "\n" not in str(err.value) and str(err.value).startswith("centroid_sigma_px=")
    cov = locate(dets, CEILING, CAM).best.to_dict()  # the default: 1 px on every axis
    assert np.allclose(cov["position_covariance_m2"], np.transpose(cov["position_covariance_m2"]))
    assert cov["centroid_sigma_px"] == {k: [1.0, 1.0] for k in "ABCD"}
    # A square seen exactly face-on is where IPPE's two planar solutions merge: the pose is not
    # determined to first order there (a fold), and the covariance says so (null in JSON).
    flat = locate(_project(_looking_up((2.1, 1.9, 1.25)), "ABCD"), CEILING, CAM).best.to_dict()
    assert flat["position_sigma_m"] == [None, None, None]
