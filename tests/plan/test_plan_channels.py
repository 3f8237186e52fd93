"""The channel plan for several cameras: safe by the plan checker for each one at every exposure
of its range, and the LEDs' channels keep co-visible LEDs apart."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.detect.limits import exposure_gain
from vlcsim.detect.plans import check_plan
from vlcsim.errors import ParameterError
from vlcsim.plan.channels import assign_channels, plan_channels, shared_weight
from vlcsim.plan.model import LedModel, camera_setup

LED = LedModel()


@pytest.fixture(scope="module")
def two_phones():
    return [camera_setup(c, width_px=640, exposure_range_s=(5e-5, 2e-4), led=LED)
            for c in ("pixel4", "iphone6")]


@pytest.mark.slow
def test_plan_for_two_cameras_passes_the_checker_for_both(two_phones):
    plan = plan_channels(two_phones, plan_rows=96)
    assert len(plan) >= 2
    for s in two_phones:
        for e in np.geomspace(5e-5, 2e-4, 9):   # denser than the planner's own samples
            verdict = check_plan(s.camera, plan, exposure_s=e, window="hann", samples=96)
            assert verdict.safe, (s.name, e, [c.describe() for c in verdict.conflicts])
            assert np.all(exposure_gain(plan, e) >= 0.1)   # no channel near an exposure null
    # the same plan is not safe for a 48-row blob (the main lobes double): the rows matter
    assert not all(check_plan(s.camera, plan, exposure_s=5e-5, samples=48).safe
                   for s in two_phones)


@pytest.mark.slow
def test_one_camera_gets_at_least_the_channels_of_two(two_phones):
    both = plan_channels(two_phones, plan_rows=96)
    assert len(plan_channels(two_phones[:1], plan_rows=96)) >= len(both)


def test_no_band_is_one_line_error():
    """An 8-row blob's main lobe is the whole row Nyquist band: no channel fits."""
    lumia = camera_setup("lumia1020", width_px=320, exposure_range_s=(5e-5, 2e-4), led=LED)
    with pytest.raises(ParameterError) as err:
        plan_channels([lumia], plan_rows=8)
    assert "\n" not in str(err.value) and "Hz" in str(err.value)


def test_channels_keep_covisible_leds_apart():
    # a chain 0-1-2-3-4 of co-visible neighbours: two channels colour it with no shared pair
    w = np.zeros((5, 5))
    for i in range(4):
        w[i, i + 1] = w[i + 1, i] = 3.0
    ch = assign_channels(w, 2)
    assert shared_weight(w, ch) == 0.0 and set(ch.tolist()) == {0, 1}
    # a triangle with two channels: one pair must share, the lightest one
    t = np.array([[0, 5, 1], [5, 0, 4], [1, 4, 0]], float)
    assert shared_weight(t, assign_channels(t, 2)) == 1.0
