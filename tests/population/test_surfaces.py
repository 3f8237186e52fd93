"""Textured bright surfaces and the foreign objects in view: in the scene dict with their texture,
rendered with the labelled pattern (the projected wave vector of its stripes), counted in view
by the geometry (ahead: in view; behind the camera or behind a box: not), views held upright."""

import dataclasses
import math

import numpy as np
import pytest

from vlcsim.population.config import population_config_from_dict
from vlcsim.population.rooms import (
    Box,
    Surface,
    View,
    draw_room,
    draw_views,
    load_room,
    objects_in_view,
    scene_dict,
    surface_radiance,
    upright_pose,
)
from vlcsim.textures import pattern_waves, surface_pattern

from .conftest import tiny_raw

DISTANCE_M = 2.5
PERIOD_M = 0.1


def _room(config, *, angle_deg=0.0, texture="stripes", boxes=()):
    """Room 0 of ``config`` without its foreign lights and openings, with one sign on wall x1
    (centre 1.3 m up, mid-wall), facing −x."""
    room = draw_room(config, 0)
    sign = Surface(surface_id="S0", texture=texture, mount="wall", wall="x1",
                   centre_m=(room.length_m - 0.02, room.width_m / 2, 1.3), u=(0.0, -1.0, 0.0),
                   v=(0.0, 0.0, 1.0), normal=(-1.0, 0.0, 0.0), half_size_m=(0.8, 0.6),
                   radiance=20.0, dark=0.1, period_m=PERIOD_M, angle_deg=angle_deg,
                   rgb=(1.1, 1.0, 0.9), seed=5)
    return dataclasses.replace(room, surfaces=(sign,), openings=(), boxes=tuple(boxes),
                               emitters=tuple(e for e in room.emitters if e.role != "foreign"))


def _view(room, *, azimuth_deg=0.0):
    """A level, upright landscape view from DISTANCE_M in front of the sign, at its height."""
    sign = room.surfaces[0]
    position = (sign.centre_m[0] - DISTANCE_M, sign.centre_m[1], sign.centre_m[2])
    pose = upright_pose(position, tilt_deg=90.0, azimuth_deg=azimuth_deg)
    return View(room=room.index, index=0, world_from_camera=tuple(map(tuple, pose)), portrait=False,
                tilt_deg=90.0, images=(), render_seed=3, aim="across")


@pytest.fixture(scope="module")
def config():
    return population_config_from_dict(tiny_raw())


@pytest.mark.slow
def test_the_defaults_draw_textured_surfaces_views_across_and_more_foreign_objects():
    config = population_config_from_dict({"generator": {"seed": 3, "rooms": 12}})
    rooms = [draw_room(config, i) for i in range(12)]
    surfaces = [s for r in rooms for s in r.surfaces]
    lo, hi = config.surfaces["count"].support
    assert all(lo <= len(r.surfaces) <= hi for r in rooms) and surfaces
    assert {s.texture for s in surfaces} == {"stripes", "checker", "text"}
    for r in rooms:
        for s in r.surfaces:
            n = np.asarray(s.normal)
            assert np.isclose(np.dot(s.u, n), 0) and np.isclose(np.dot(s.v, n), 0)
            c = np.asarray(s.centre_m)   # inside the room, 2 cm off its wall or ceiling
            assert np.all(c > 0) and c[0] < r.length_m and c[1] < r.width_m and c[2] < r.ceiling_m
    views = [v for r in rooms for v in draw_views(config, r)]
    across = [v for v in views if v.aim == "across"]
    assert across and len(across) < len(views)
    for v in across:   # held upright: the sensor's rows (landscape) or columns (portrait) level
        pose = np.asarray(v.world_from_camera)
        assert abs(pose[2, 1 if v.portrait else 0]) < math.sin(math.radians(5.0)) + 1e-9
        assert 60 <= v.tilt_deg <= 90


def test_surfaces_draw_from_their_own_stream():
    """Changing the surfaces' distributions changes no other draw of the room."""
    a = population_config_from_dict(tiny_raw())
    b = population_config_from_dict(tiny_raw(surfaces={"count": 3, "texture": "text"}))
    ra, rb = draw_room(a, 1), draw_room(b, 1)
    assert dataclasses.replace(ra, surfaces=()) == dataclasses.replace(rb, surfaces=())
    assert len(rb.surfaces) == 3 and {s.texture for s in rb.surfaces} == {"text"}


def test_the_surface_is_in_the_scene_dict_with_its_texture(config):
    room = _room(config)
    view = _view(room)
    d = scene_dict(room, view, room.camera_preset(), spp=1, max_depth=1)
    entry = d["surface_S0"]
    radiance = entry["emitter"]["radiance"]
    assert entry["emitter"]["type"] == "area" and radiance["type"] == "bitmap" and radiance["raw"]
    texels = np.array(radiance["bitmap"])
    assert np.array_equal(texels, surface_radiance(room.surfaces[0]))
    # bright parts at radiance × rgb, dark ones at `dark` of it
    assert texels.max(axis=(0, 1)) == pytest.approx(20.0 * np.array([1.1, 1.0, 0.9]), rel=1e-6)
    assert texels.min(axis=(0, 1)) == pytest.approx(2.0 * np.array([1.1, 1.0, 0.9]), rel=1e-6)
    assert room.structure.count("surfaces:1") == 1


@pytest.mark.parametrize("texture", ["stripes", "checker", "text"])
def test_patterns_span_dark_to_bright_with_the_drawn_period(texture):
    p = surface_pattern(texture, width_m=1.0, height_m=1.0, period_m=0.125, angle_deg=0.0,
                        dark=0.2, seed=1, texels=256)
    assert p.min() == pytest.approx(0.2) and p.max() == pytest.approx(1.0)
    # level lines: the rows' means (one column of a checker, whose rows' means cancel) have
    # their fundamental at 8 periods up the side
    profile = p[:, 3] if texture == "checker" else p.mean(axis=1)
    spectrum = np.abs(np.fft.rfft(profile - profile.mean()))
    assert int(np.argmax(spectrum)) == 8


def test_a_surface_ahead_is_in_view_and_one_behind_the_camera_is_not(config):
    room = _room(config)
    camera = room.camera_preset()
    ahead = objects_in_view(room, _view(room).world_from_camera, camera)
    assert [o["object_id"] for o in ahead] == ["S0"]
    sign = ahead[0]
    assert sign["in_view"] and not sign["hidden"] and sign["distance_m"] == pytest.approx(DISTANCE_M)
    assert sign["centre_px"] == pytest.approx([camera.cx_px, camera.cy_px], abs=1e-9)
    # the sign's 1.6 m × 1.2 m outline, projected: fx·1.6/d by fy·1.2/d pixels
    assert sign["area_px"] == pytest.approx(camera.fx_px * 1.6 * camera.fy_px * 1.2 / DISTANCE_M ** 2,
                                            rel=1e-9)
    x0, y0, x1, y1 = sign["bbox_px"]   # the pixels it reaches: its extent + 1 ± 1
    assert x1 - x0 == pytest.approx(camera.fx_px * 1.6 / DISTANCE_M + 1, abs=1.0)
    assert y1 - y0 == pytest.approx(camera.fy_px * 1.2 / DISTANCE_M + 1, abs=1.0)
    # level stripes of period P seen from d: fy·P/d rows per period, nothing along a row
    (wave,) = sign["waves"]
    assert wave["readout_cycles_per_px"] == pytest.approx(DISTANCE_M / (camera.fy_px * PERIOD_M))
    assert wave["row_cycles_per_px"] == pytest.approx(0.0, abs=1e-12)
    assert wave["hz"] == pytest.approx(DISTANCE_M / (camera.fy_px * PERIOD_M) / camera.row_time_s)
    assert objects_in_view(room, _view(room, azimuth_deg=180.0).world_from_camera, camera) == []
    # a box between the camera and the sign hides its centre: listed, not in view
    x = room.surfaces[0].centre_m[0] - DISTANCE_M / 2
    box = Box(centre_m=(x, room.width_m / 2, 1.0), half_size_m=(0.2, 0.2, 1.0), reflectance=0.5)
    hidden = objects_in_view(_room(config, boxes=[box]), _view(room).world_from_camera, camera)
    assert hidden[0]["hidden"] and not hidden[0]["in_view"]


def test_the_rendered_pattern_has_the_labelled_wave_vector(config):
    """Stripes at 30° seen straight on: the 2-D spectrum of the rendered sign peaks at the
    label's (row, readout) wave vector, J⁻ᵀ·k of the pattern's, within a frequency bin."""
    from vlcsim.render import render_basis

    room = _room(config, angle_deg=30.0)
    view = _view(room)
    camera = room.camera_preset()
    (sign,) = objects_in_view(room, view.world_from_camera, camera)
    (wave,) = sign["waves"]
    scene = load_room(room, view, spp=4, max_depth=1)
    image = render_basis(scene, seed=1).ambient.mean(axis=-1)
    x0, y0, x1, y1 = sign["bbox_px"]
    patch = image[y0 + 2:y1 - 2, x0 + 2:x1 - 2]
    # direct view of the emitter: the bright parts at its radiance (mean channel)
    assert np.percentile(patch, 95) == pytest.approx(20.0, rel=0.05)
    h, w = patch.shape
    size = 256
    spectrum = np.abs(np.fft.fft2((patch - patch.mean()) * np.outer(np.hanning(h), np.hanning(w)),
                                  s=(size, size)))
    ky, kx = np.unravel_index(np.argmax(spectrum), spectrum.shape)
    found = np.array([kx, ky], float)
    found[found >= size / 2] -= size
    found /= size
    expected = np.array([wave["row_cycles_per_px"], wave["readout_cycles_per_px"]])
    assert min(np.linalg.norm(found - expected), np.linalg.norm(found + expected)) < 1.5 / min(h, w)
    assert abs(expected[0]) > 0.02          # the tilt is seen: not a level-stripe case
    k = pattern_waves("stripes", period_m=PERIOD_M, angle_deg=30.0)[0]
    assert np.linalg.norm(k) == pytest.approx(1 / PERIOD_M)


def test_labels_count_the_foreign_objects_in_view(tiny_dataset):
    from vlcsim.score import load_population

    root, _ = tiny_dataset
    _, labels = load_population(root)
    classes = set()
    for lab in labels:
        objects = lab["foreign_objects"]
        assert lab["foreign_count"] == sum(o["in_view"] for o in objects)
        for o in objects:
            classes.add(o["class"])
            if o["in_view"]:
                x, y = o["centre_px"]
                assert -0.5 <= x < lab["width"] - 0.5 and -0.5 <= y < lab["height"] - 0.5
            if o["bbox_px"] is not None:
                x0, y0, x1, y1 = o["bbox_px"]
                assert 0 <= x0 < x1 <= lab["width"] and 0 <= y0 < y1 <= lab["height"]
    assert sum(lab["foreign_count"] for lab in labels) > 0 and classes
