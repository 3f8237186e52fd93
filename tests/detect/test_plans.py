"""Channel-plan checker: folded harmonics and main lobes against hand-computed values."""

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect.plans import MIN_LEVEL_DB, check_plan, harmonic_level_db, suggest_plan
from vlcsim.errors import ParameterError

CAM = get_preset("iphone6").scaled(640, 480)  # τ_row = 64.515 µs, f_s = 15500.3 Hz
BLOB_ROWS = 45  # an office panel at 640×480: Hann main lobe 4/(45 τ_row) = 1377.8 Hz


def test_the_unsafe_harmonic_plans_are_caught():
    check = check_plan(CAM, [1400.0, 2800.0, 4200.0, 5600.0, 7000.0], exposure_s=1e-4,
                       samples=BLOB_ROWS)
    assert not check.safe
    assert check.spacing_hz == pytest.approx(4 / (BLOB_ROWS * CAM.row_time_s))
    by = {(c.a, c.order, c.b): c for c in check.conflicts}
    assert by[(0, 2, 1)].separation_hz == pytest.approx(0.0, abs=1e-6)  # 2·1400 = 2800
    assert by[(0, 3, 2)].separation_hz == pytest.approx(0.0, abs=1e-6)  # 3·1400 = 4200
    # 3·2800 = 8400 Hz folds to f_s − 8400 = 7100.3 Hz: 100.3 Hz from the 7000 Hz channel.
    alias = by[(1, 3, 4)]
    assert alias.aliased and alias.kind == "harmonic"
    assert alias.separation_hz == pytest.approx(1 / CAM.row_time_s - 8400 - 7000, abs=1e-6)
    assert alias.level_db == pytest.approx(harmonic_level_db(3, 2800.0, 1e-4))
    check = check_plan(CAM, [1400.0, 4200.0, 7000.0], exposure_s=1e-4, samples=BLOB_ROWS)
    assert {(0, 1), (0, 2)} <= check.ambiguous_pairs  # 3·1400 = 4200, 5·1400 = 7000
    assert check.to_dict()["safe"] is False


def test_harmonic_levels_and_main_lobe_pairs():
    # Box integration: |sinc(k f τ)| / (k |sinc(f τ)|); as τ → 0 the square wave's 1/k.
    assert harmonic_level_db(3, 1000.0, 1e-9) == pytest.approx(-20 * np.log10(3), abs=1e-6)
    f, tau = 2800.0, 1e-4
    expected = abs(np.sin(3 * np.pi * f * tau) / (3 * np.pi * f * tau)) \
        / (3 * abs(np.sin(np.pi * f * tau) / (np.pi * f * tau)))
    assert harmonic_level_db(3, f, tau) == pytest.approx(20 * np.log10(expected), abs=1e-9)
    close = check_plan(CAM, {"A": 2000.0, "B": 2000.0 + 1300.0}, exposure_s=1e-4,
                       samples=BLOB_ROWS, orders=())
    assert [(c.kind, c.a, c.b) for c in close.conflicts] == [("main lobe", "A", "B")]
    apart = check_plan(CAM, {"A": 2000.0, "B": 2000.0 + 1400.0}, exposure_s=1e-4,
                       samples=BLOB_ROWS, orders=())
    assert apart.safe


def test_foreign_lines_and_nyquist():
    check = check_plan(CAM, [600.0, 2250.0], samples=BLOB_ROWS, foreign_hz=[100.0],
                       min_level_db=-np.inf)
    assert any(c.a == "foreign 100 Hz" and c.b == 0 for c in check.conflicts)  # 6·100 = 600
    over = check_plan(CAM, [2000.0, 9000.0], samples=BLOB_ROWS)
    assert [c.kind for c in over.conflicts if c.b is None] == ["nyquist"]
    with pytest.raises(ParameterError, match="candidates_hz"):
        check_plan(CAM, [], samples=BLOB_ROWS)


def test_suggested_plans_are_safe_and_lowest_first():
    plan = suggest_plan(CAM, 3, f_min_hz=600.0, exposure_s=1e-4, samples=BLOB_ROWS,
                        min_level_db=-30.0)
    assert len(plan) == 3 and plan == sorted(plan)
    assert check_plan(CAM, plan, exposure_s=1e-4, samples=BLOB_ROWS, min_level_db=-30.0).safe
    assert MIN_LEVEL_DB < -30.0
    with pytest.raises(ParameterError, match="count"):
        suggest_plan(CAM, 6, f_min_hz=600.0, exposure_s=1e-4, samples=BLOB_ROWS)
