"""The parameter registry: ranges with open/closed ends, strict TOML types, stages."""

from __future__ import annotations

import pytest

from vlcsim.errors import ParameterError
from vlcsim.sweep.parameters import LEVELS, PARAMETERS, strict_bool, strict_int


def test_ranges_and_open_ends():
    duty = PARAMETERS["duty"]
    assert duty.check("duty", 0.25) == 0.25
    for bad in (0.0, 1.0, float("nan"), "0.5", True):
        with pytest.raises(ParameterError, match="duty"):
            duty.check("duty", bad)
    assert PARAMETERS["spp"].check("spp", 16.0) == 16 and isinstance(
        PARAMETERS["spp"].check("spp", 16.0), int)


@pytest.mark.parametrize("value", ["80", True, 8.5, None, [80]])
def test_strict_int_refuses_non_integers(value):
    with pytest.raises(ParameterError, match="width"):
        strict_int("width", value, 8, 100)


@pytest.mark.parametrize("value", ["no", "false", 0, 1, None])
def test_strict_bool_refuses_non_booleans(value):
    with pytest.raises(ParameterError, match="log"):
        strict_bool("log", value)
    assert strict_bool("log", False) is False


def test_every_parameter_has_a_stage_and_a_unit():
    assert {p.level for p in PARAMETERS.values()} == set(LEVELS)
    assert all(p.unit for p in PARAMETERS.values() if p.kind != "str")
