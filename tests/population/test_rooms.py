"""Room draws and their Mitsuba scenes: pure functions of the seed; plans safe; poses exact."""

import json
import math

import numpy as np
import pytest

from vlcsim.detect.plans import check_plan
from vlcsim.population.config import population_config_from_dict
from vlcsim.population.rooms import draw_room, draw_views, load_room, look_up_pose

from .conftest import tiny_raw


def test_the_same_seed_draws_the_same_room_and_views(tiny_config):
    a, b = draw_room(tiny_config, 1), draw_room(tiny_config, 1)
    assert json.dumps(a.to_dict(), sort_keys=True) == json.dumps(b.to_dict(), sort_keys=True)
    assert [v.to_dict() for v in draw_views(tiny_config, a)] == \
        [v.to_dict() for v in draw_views(tiny_config, b)]
    assert a.to_dict() != draw_room(tiny_config, 0).to_dict()
    other = population_config_from_dict(tiny_raw(seed=99))
    assert draw_room(other, 1).to_dict() != a.to_dict()


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["office", "corridor", "shop", "hall", "atrium"])
def test_every_kind_draws_a_room_in_its_ranges_with_a_safe_plan(kind):
    config = population_config_from_dict({"generator": {"kinds": kind, "seed": 5,
                                                        "tags": {"unsafe_share": 0.0}}})
    table = config.kind_tables[kind]
    for index in range(3):
        room = draw_room(config, index)
        lo, hi = table["ceiling_m"].support
        assert lo <= room.ceiling_m <= hi and room.kind == kind
        camera = room.camera_preset()
        if room.plan_hz:
            for e in config.camera["exposure_s"].support:
                assert check_plan(camera, room.plan_hz, exposure_s=e, window="hann",
                                  samples=min(64, camera.height)).safe is room.plan_safe
        tags = [e for e in room.emitters if e.role == "tag"]
        assert {e.channel for e in tags} <= set(room.plan_hz)
        for k, (low, high) in room.channel_hz.items():
            assert low < room.plan_hz[k] < high
        assert sum(e.modulated for e in room.emitters) <= config.max_emitters


def test_an_unsafe_share_gives_plans_the_checker_refuses():
    config = population_config_from_dict({"generator": {
        "kinds": "office", "seed": 2, "tags": {"unsafe_share": 1.0, "channels": 3},
        "camera": {"preset": "iphone6", "width_px": 320}}})
    rooms = [draw_room(config, i) for i in range(4)]
    unsafe = [r for r in rooms if len(r.plan_hz) > 1]
    assert unsafe and all(not r.plan_safe and r.plan_conflicts for r in unsafe)


@pytest.mark.parametrize(("tilt", "azimuth", "yaw"), [(0, 0, 0), (30, 45, 10), (59, 200, 300)])
def test_look_up_pose_is_a_rotation_tilted_from_the_zenith(tilt, azimuth, yaw):
    pose = look_up_pose((1.0, 2.0, 1.5), tilt_deg=tilt, azimuth_deg=azimuth, yaw_deg=yaw)
    r = pose[:3, :3]
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(r), 1)
    assert math.degrees(math.acos(r[2, 2])) == pytest.approx(tilt, abs=1e-9)  # optical axis
    if tilt:
        assert math.degrees(math.atan2(r[1, 2], r[0, 2])) % 360 == pytest.approx(azimuth % 360)
    assert np.allclose(pose[:3, 3], (1.0, 2.0, 1.5))


def test_loaded_scene_has_the_drawn_geometry(tiny_config):
    room = draw_room(tiny_config, 0)
    view = draw_views(tiny_config, room)[0]
    scene = load_room(room, view, spp=1, max_depth=2)
    drawn = {e.led_id: e for e in room.emitters if e.modulated}
    assert [led.led_id for led in scene.leds] == list(drawn)
    for led in scene.leds:
        e = drawn[led.led_id]
        assert np.allclose(led.centre_m, e.centre_m, atol=1e-5)
        if e.type != "dome":
            assert np.allclose(led.normal, e.normal, atol=1e-6)
        if e.role == "tag":
            assert led.waveform.frequency_hz == room.plan_hz[e.channel]
            assert led.core_radiance > 0   # photometric: cd → radiance
    assert np.allclose(scene.world_from_camera, np.asarray(view.world_from_camera), atol=1e-6)


def test_a_luminaire_given_in_lumens_emits_that_flux():
    """Φ = L₀·A_eff·F (vlcsim.luminaire): the loaded tag's core radiance times its effective area
    and its beam's flux factor, in photometric units, is the drawn flux."""
    from vlcsim.luminaire import luminance_per_channel_radiance
    from vlcsim.spectral import DEFAULT_CAMERA, DEFAULT_LED

    raw = tiny_raw(rooms=1, views_per_room=1, images_per_view=1)
    raw["generator"]["kinds"]["office"] |= {"flux_lm": [800.0, 1200.0], "type": "downlight"}
    config = population_config_from_dict(raw)
    room = draw_room(config, 0)
    scene = load_room(room, draw_views(config, room)[0], spp=1, max_depth=1)
    drawn = {e.led_id: e for e in room.emitters}
    kappa = luminance_per_channel_radiance(DEFAULT_LED, DEFAULT_CAMERA)
    tags = [led for led in scene.leds if drawn[led.led_id].role == "tag"]
    assert tags
    for led in tags:
        lum = led.luminaire
        flux = led.core_radiance * kappa * lum.effective_area_m2(led.area_m2) * lum.beam.flux_factor()
        assert flux == pytest.approx(drawn[led.led_id].flux_lm, rel=1e-9)
        assert 800 <= drawn[led.led_id].flux_lm <= 1200 and drawn[led.led_id].intensity_cd is None


@pytest.mark.slow
def test_analytic_and_mesh_rectangles_render_the_same_light(tiny_config):
    """The two ways of building rectangle emitters (meshes share kernels across rooms) give the
    same basis images of the panels, to Monte Carlo noise."""
    from vlcsim.render import render_basis

    room = draw_room(tiny_config, 0)
    view = draw_views(tiny_config, room)[0]
    sums = {}
    for kind in ("mesh", "analytic"):
        scene = load_room(room, view, spp=8, max_depth=2, rectangles=kind)
        basis = render_basis(scene, seed=3)
        sums[kind] = {k: float(v.sum()) for k, v in basis.leds.items()} | {
            "ambient": float(basis.ambient.sum())}
    panels = [e.led_id for e in room.emitters if e.type == "panel" and e.modulated]
    assert panels
    for key in panels + ["ambient"]:
        assert sums["mesh"][key] == pytest.approx(sums["analytic"][key], rel=0.01, abs=1e-6), key
