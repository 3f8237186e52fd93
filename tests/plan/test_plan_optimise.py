"""The layout optimiser: mounting sites, the stretched grids, the paired acceptance test, and a
descent that never ends worse than its start."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.plan.model import LedModel, Model, camera_setup, draw_poses
from vlcsim.plan.optimise import (
    Mounting,
    improves,
    lattice,
    objective_key,
    optimise,
    plan_layout,
    snap,
)
from vlcsim.plan.room import parse_room, regular_grid


def test_sites_are_on_the_grid_through_the_centre_inside_the_margin():
    room = parse_room("4x3x3")
    sites = Mounting(grid_step_m=0.5, margin_m=0.3).sites(room)
    assert np.all(sites[:, :2] >= 0.3 - 1e-9) and np.all(sites[:, 0] <= 3.7 + 1e-9)
    assert np.all(sites[:, 1] <= 2.7 + 1e-9) and np.allclose(sites[:, 2], room.mount_z_m)
    assert np.any(np.all(np.isclose(sites[:, :2], [2.0, 1.5]), axis=1))   # the centre
    steps = (sites[:, :2] - [2.0, 1.5]) / 0.5
    assert np.allclose(steps, np.round(steps), atol=1e-9)
    assert len(sites) == 7 * 5


def test_regular_grid_and_its_stretched_versions():
    room = parse_room("10x8x3")
    grid = regular_grid(room, 20)
    assert grid.shape == (20, 3)
    assert np.allclose(np.unique(grid[:, 0]), [1, 3, 5, 7, 9])
    assert np.allclose(np.unique(grid[:, 1]), [1, 3, 5, 7])
    assert np.allclose(lattice(room, 20, 1.0), grid)
    wide = lattice(room, 20, 0.5)
    assert np.allclose(np.unique(wide[:, 0]), np.linspace(0.5, 9.5, 5))
    assert np.allclose(np.unique(wide[:, 1]), np.linspace(0.5, 7.5, 4))
    sites = Mounting().sites(room)
    index = snap(grid, sites)
    assert len(set(index.tolist())) == 20
    assert np.max(np.hypot(*(sites[index, :2] - grid[:, :2]).T)) < 0.1


@pytest.fixture(scope="module")
def small():
    room = parse_room("4x4x3")
    led = LedModel()
    setups = [camera_setup("pixel4", width_px=320, exposure_range_s=(5e-5, 2e-4), led=led)]
    model = Model(room, setups, led=led, plan_rows=48)
    poses = draw_poses(room, grid_step_m=0.8, poses_per_point=3, seed=2)
    return model, poses


@pytest.mark.slow
def test_paired_test_refuses_noise_and_takes_a_real_gain(small):
    model, poses = small
    channels = [645.845]
    _, _, a = plan_layout(model, poses, [[2.0, 2.0, 2.99]], channels, target_error_m=1.0)
    _, _, b = plan_layout(model, poses, [[2.0, 2.0, 2.99], [0.6, 0.6, 2.99]], [645.845],
                          target_error_m=1.0, channel_of=[0, 0])
    assert not improves(a, a, "coverage", z=2.0)
    # a far-away LED on its own channel adds coverage where the first one is out of view
    _, _, c = plan_layout(model, poses, [[2.0, 2.0, 2.99], [0.6, 0.6, 2.99]], [645.845, 2000.0],
                          target_error_m=1.0, channel_of=[0, 1])
    assert objective_key(c.summary, "coverage") > objective_key(a.summary, "coverage")
    assert improves(c, a, "coverage", z=0.0)
    assert objective_key(b.summary, "coverage")[0] <= objective_key(c.summary, "coverage")[0]


@pytest.mark.slow
def test_descent_never_ends_worse_than_the_snapped_grid(small):
    model, poses = small
    channels = [645.845]
    res = optimise(model, poses, 2, channels, mounting=Mounting(grid_step_m=0.4),
                   target_error_m=1.0, max_evaluations=30, seed=0)
    assert res.evaluations <= 30 + 2
    assert res.key >= res.start_key
    assert len(set(res.site_index.tolist())) == 2
    with pytest.raises(ParameterError, match="leds"):
        optimise(model, poses, 10_000, channels, mounting=Mounting(), target_error_m=1.0)
