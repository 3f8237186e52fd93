"""vlcsim.twin (the library of ``vlcsim fit-twin``) and the command: a synthetic room's luminaires
are recovered from three of its own renders; the written scene, the photo sizes, the geometry of
the radius at the LED, and one-line errors."""

from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

from vlcsim import twin
from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.errors import ParameterError
from vlcsim.positioning.locate import MapLed

#: A 800×450 phone with the lumia1020's sensor, τ_row 25 µs, 2-row (50 µs) exposure.
CAM = replace(get_preset("lumia1020"), name="synthetic", width=800, height=450, fx_px=900.0,
              fy_px=900.0, cx_px=399.5, cy_px=224.5, row_time_s=25e-6, exposure_s=50e-6,
              exposure_rounding="none", exposure_step_s=None)
LEDS = [MapLed("a", 2000.0, (0.18, 0.15, 2.4)), MapLed("b", 2500.0, (-0.18, 0.15, 2.4)),
        MapLed("c", 3000.0, (-0.18, -0.15, 2.4)), MapLed("d", 3500.0, (0.18, -0.15, 2.4)),
        MapLed("e", 4000.0, (0.0, 0.0, 2.4))]
RADIUS_M, BEAM_N = 0.04, 2.0
INTENSITY_CD = {"a": 180.0, "b": 240.0, "c": 210.0, "d": 300.0, "e": 270.0}
TRUTH = {"led_edge": "0.3", "led_skirt_length": "0.25", "led_beam_n": str(BEAM_N),
         **{f"led_{i}_radius_m": str(RADIUS_M) for i in INTENSITY_CD},
         **{f"led_{i}_intensity_cd": str(v) for i, v in INTENSITY_CD.items()}}


def look_at(centre, target=(0.0, 0.0, 2.4), up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """world_from_camera (OpenCV axes) of a camera at ``centre`` looking at ``target``."""
    centre = np.asarray(centre, float)
    z = np.asarray(target) - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = np.column_stack([x, np.cross(z, x), z]), centre
    return pose


POSES = [look_at((0.4, -0.2, 1.2)), look_at((0.9, 0.3, 1.3)), look_at((-0.6, -0.3, 1.2))]


def _map(path):
    path.write_text("".join(f'[[led]]\nid = "{m.led_id}"\nfrequency_hz = {m.frequency_hz}\n'
                            f"position_m = {list(m.position_m)}\n\n" for m in LEDS))
    return path


@pytest.mark.slow
def test_fit_twin_recovers_a_synthetic_rooms_luminaires(tmp_path, capsys):
    """Three renders of a synthetic room (five dome LEDs, known radius, intensities, beam and
    profile; 19–40° off axis) through the camera's sensor, ISP and JPEG: ``vlcsim fit-twin``
    poses them (within 5 cm: PnP on 0.36 m of LEDs from 1.3 m) and recovers every intensity
    within 5 %, the radius within 5 % and the beam exponent within 0.2; the written scene holds
    the fit; its JSON keeps the per-LED criteria."""
    scene = twin.write_scene(tmp_path / "truth.xml", LEDS, TRUTH)
    photos = []
    for k, pose in enumerate(POSES):
        rgb, _, _ = twin.render_window(scene, {}, pose, CAM, (0, 0, CAM.width, CAM.height), spp=4,
                                       seed=k + 1, exposure_s=CAM.exposure_s, iso=100.0)
        photos.append(tmp_path / f"photo{k}.jpg")
        cv2.imwrite(str(photos[-1]), rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    camera = CAM.to_file(tmp_path / "phone.toml")
    out = tmp_path / "twin.xml"
    assert main(["fit-twin", *map(str, photos), "--map", str(_map(tmp_path / "map.toml")),
                 "--camera", str(camera), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for k, pose in enumerate(POSES):
        found = np.asarray(doc["photos"][f"photo{k}.jpg"]["world_from_camera"])
        assert np.linalg.norm(found[:3, 3] - pose[:3, 3]) < 0.05  # 4 % of the distance
    for led, cd in INTENSITY_CD.items():
        assert doc["leds"][led]["intensity_cd"] == pytest.approx(cd, rel=0.05), led
        assert doc["leds"][led]["radius_m"] == pytest.approx(RADIUS_M, rel=0.05), led
    assert doc["beam_n"] == pytest.approx(BEAM_N, abs=0.2)
    from vlcsim.scene import list_leds

    written = {info.led_id: info.luminaire for info in list_leds(out)}
    assert written["d"].intensity_cd == pytest.approx(doc["leds"]["d"]["intensity_cd"], rel=1e-3)
    assert written["d"].beam.n == pytest.approx(doc["beam_n"], abs=1e-3)
    assert doc["criteria_total"] == 15 * len(twin.CRITERIA) and 0 <= doc["criteria_met"] <= 105
    assert {(e["photo"], e["led_id"]) for e in doc["per_led"]} == {
        (f"photo{k}.jpg", m.led_id) for k in range(3) for m in LEDS}


def test_written_scene_has_the_maps_leds_and_the_given_luminaires(tmp_path):
    from vlcsim.scene import list_leds

    path = twin.write_scene(tmp_path / "room.xml", LEDS, TRUTH)
    found = {info.led_id: info for info in list_leds(path)}
    assert set(found) == {m.led_id for m in LEDS}
    for m in LEDS:
        info = found[m.led_id]
        np.testing.assert_allclose(info.centre_m, m.position_m, atol=1e-6)
        assert info.waveform.frequency_hz == m.frequency_hz
        assert info.luminaire.intensity_cd == INTENSITY_CD[m.led_id]
        assert info.luminaire.beam.n == BEAM_N and info.luminaire.shape == "sphere"
    assert len({info.waveform.jitter_seed for info in found.values()}) == len(LEDS)
    with pytest.raises(ParameterError, match="scene parameter"):
        twin.scene_xml(LEDS, {"led_z_radius_m": "1"})
    with pytest.raises(ParameterError, match="led id"):
        twin.scene_xml([MapLed("a b", 1000.0, (0, 0, 2))])


def test_photo_camera_native_resized_crop_or_refused():
    cam = get_preset("lumia1020")
    assert twin.photo_camera((4352, 7712), cam) == (cam, "native")
    half, how = twin.photo_camera((2176, 3856), cam)
    assert how.startswith("resized") and half.row_time_s == pytest.approx(2 * cam.row_time_s)
    crop, how = twin.photo_camera((3000, 5000), cam)
    assert "crop" in how and crop.row_time_s == cam.row_time_s and crop.fx_px == cam.fx_px
    assert twin.to_native((100, 200, 64, 32), crop, cam) == (1456, 876, 64, 32)
    assert twin.to_native((100, 200, 64, 32), half, cam) == (200, 400, 128, 64)
    with pytest.raises(ParameterError, match="photo"):
        twin.photo_camera((5000, 9000), cam)


def test_radius_at_led_is_the_distance_on_the_disc_facing_the_camera():
    """Points on the plane through an LED facing the camera, projected by the pinhole, come back
    at their distance from the LED (30° off the optical axis, where r_px·d/f is 33 % off
    radially)."""
    pose = np.eye(4)  # the camera frame is the world
    centre = np.array([np.tan(np.radians(30)), 0.0, 1.0])
    n = centre / np.linalg.norm(centre)
    u = np.cross(n, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    pts = [centre + r * (np.cos(a) * u + np.sin(a) * np.cross(n, u))
           for r, a in ((0.01, 0.0), (0.02, 1.0), (0.03, 2.5))]
    cam = get_preset("lumia1020")
    px = [(cam.fx_px * p[0] / p[2] + cam.cx_px, cam.fy_px * p[1] / p[2] + cam.cy_px) for p in pts]
    r = twin.radius_at_led([p[0] for p in px], [p[1] for p in px], cam, pose, centre)
    np.testing.assert_allclose(r, [0.01, 0.02, 0.03], rtol=1e-9)


@pytest.mark.parametrize(("flag", "value", "name"), [("--refine", "9", "--refine"),
                                                      ("--out", "twin.txt", "--out"),
                                                      ("--spp", "0", "--spp")])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, flag, value, name):
    photo = tmp_path / "p.jpg"
    cv2.imwrite(str(photo), np.zeros((45, 80, 3), np.uint8))
    argv = ["fit-twin", str(photo), "--map", str(_map(tmp_path / "map.toml")), "--camera",
            "lumia1020", flag, str(tmp_path / value) if flag == "--out" else value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"vlcsim fit-twin: error: {name}=")
    assert main(["fit-twin", str(tmp_path / "none.jpg"), "--map", str(tmp_path / "map.toml"),
                 "--camera", "lumia1020"]) == 2
    assert "photos=" in capsys.readouterr().err


def test_no_photo_posed_is_one_line_exit_2(tmp_path, capsys):
    """A photo without LEDs: skipped with its reason, then no photo to fit: one error line."""
    photo = tmp_path / "dark.jpg"
    cv2.imwrite(str(photo), np.zeros((450, 800, 3), np.uint8))
    camera = CAM.to_file(tmp_path / "phone.toml")
    assert main(["fit-twin", str(photo), "--map", str(_map(tmp_path / "map.toml")), "--camera",
                 str(camera), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "dark.jpg: skipped: detected map LEDs" in captured.err
    assert captured.err.strip().splitlines()[-1].startswith("vlcsim fit-twin: error: photos=")


#: A 160×120 phone looking straight up at two large domes 1.2 m above it (40 rows tall: 5 and
#: 6 band periods), 25 µs rows, 50 µs exposure.
SMALL = replace(CAM, width=320, height=240, fx_px=800.0, fy_px=800.0, cx_px=159.5, cy_px=119.5)
PAIR = [MapLed("p", 5000.0, (0.1, 0.0, 2.4)), MapLed("q", 6000.0, (-0.1, 0.0, 2.4))]


def test_oscillator_offsets_are_recovered_from_a_render_and_written_into_the_scene(tmp_path):
    """Two tags whose oscillators run +1.5 % and −1.0 % off their channels (``frequency_error``
    in the scene): :func:`fit_frequency_offsets` recovers each offset from the render's measured
    band frequencies within 3σ (its σ: the Cramér–Rao bound, < 0.5 % on these 10-period
    blobs), and a twin written on a
    base scene that does not declare the offsets carries them into its waveforms."""
    from vlcsim.detect import detect
    from vlcsim.scene import list_leds

    truth = {"p": 0.015, "q": -0.010}
    params = {"led_edge": "0.5", "led_skirt_length": "0.1",
              **{f"led_{m.led_id}_radius_m": "0.06" for m in PAIR},
              **{f"led_{m.led_id}_intensity_cd": "150" for m in PAIR},
              **{f"led_{k}_frequency_error": str(v) for k, v in truth.items()}}
    scene = twin.write_scene(tmp_path / "truth.xml", PAIR, params)
    assert {i.led_id: i.waveform.frequency_error for i in list_leds(scene)} == truth
    pose = look_at((0.0, 0.0, 1.2), up=(1.0, 0.0, 0.0))
    rgb, _, _ = twin.render_window(scene, {}, pose, SMALL, (0, 0, SMALL.width, SMALL.height), spp=4,
                                   seed=1, exposure_s=SMALL.exposure_s, iso=100.0)
    candidates = {m.led_id: m.frequency_hz for m in PAIR}
    found = detect(rgb, camera=SMALL, candidates_hz=candidates)
    posed = twin.PosedPhoto("render", rgb, SMALL, "native", pose, tuple(found))
    fitted = twin.fit_frequency_offsets([posed], candidates)
    assert set(fitted) == set(truth)
    for led, error in truth.items():
        got = fitted[led]
        assert abs(got["frequency_error"] - error) < max(3 * got["sigma"], 1e-4), (led, got)
        assert 0 < got["sigma"] < 5e-3 and got["views"] == 1   # well below the offsets
    # into a base scene that declares no offsets (only its luminaire values): added per LED
    base = tmp_path / "base.xml"
    base.write_text(twin.scene_xml(PAIR).replace(
        '                <float name="frequency_error" value="$led_p_frequency_error"/>\n', "")
        .replace('    <default name="led_p_frequency_error" value="0"/>\n', ""), encoding="utf-8")
    out = twin.write_twin(tmp_path / "twin.xml", base, PAIR,
                          {f"led_{k}_frequency_error": f"{v['frequency_error']:.6f}"
                           for k, v in fitted.items()})
    written = {i.led_id: i.waveform.frequency_error for i in list_leds(out)}
    assert written == pytest.approx({k: v["frequency_error"] for k, v in fitted.items()}, abs=1e-6)
