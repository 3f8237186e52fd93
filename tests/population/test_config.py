"""Population configs: distributions parse and draw within their support; bad input is one line."""

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.population.config import parse_dist, population_config_from_dict

from .conftest import tiny_raw


def test_distributions_draw_within_their_support():
    rng = np.random.default_rng(0)
    u = parse_dist("u", [2.0, 3.0])
    lg = parse_dist("l", {"log": [1e-5, 1e-3]})
    it = parse_dist("i", {"int": [2, 4]})
    x = np.array([u.draw(rng) for _ in range(4000)])
    y = np.array([lg.draw(rng) for _ in range(4000)])
    k = np.array([it.draw(rng) for _ in range(4000)])
    assert 2 <= x.min() and x.max() <= 3 and abs(x.mean() - 2.5) < 0.02
    # log-uniform: log10 is uniform on [-5, -3], mean -4
    assert 1e-5 <= y.min() and y.max() <= 1e-3 and abs(np.log10(y).mean() + 4) < 0.03
    assert set(k) == {2, 3, 4} and all(abs(np.mean(k == v) - 1 / 3) < 0.03 for v in (2, 3, 4))
    assert parse_dist("f", 3.5).draw(rng) == 3.5


def test_choice_weights_set_the_frequencies():
    rng = np.random.default_rng(1)
    d = parse_dist("c", {"choice": ["a", "b"], "weights": [3, 1]}, choices=("a", "b"))
    draws = [d.draw(rng) for _ in range(8000)]
    assert abs(draws.count("a") / 8000 - 0.75) < 0.015     # binomial σ = 0.005


@pytest.mark.parametrize(("spec", "kw", "fragment"), [
    ([3.0, 2.0], {}, "low <= high"),
    ({"log": [0.0, 1.0]}, {}, "0 < low"),
    ({"int": [1.5, 3]}, {}, "integer bounds"),
    ({"uniform": [1, 2], "log": [1, 2]}, {}, "a number, [low, high]"),
    (50.0, {"low": 0.0, "high": 10.0}, "in [0, 10]"),
    ({"choice": ["x"]}, {"choices": ("a", "b")}, "a non-empty list of a, b"),
    ({"choice": ["a", "b"], "weights": [1]}, {"choices": ("a", "b")}, "2 weights"),
])
def test_bad_distributions_are_one_line_errors(spec, kw, fragment):
    with pytest.raises(ParameterError) as err:
        parse_dist("x", spec, **kw)
    assert fragment in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(("path", "value", "fragment"), [
    (("rooms",), 0, "generator.rooms"),
    (("camera", "tilt_deg"), [0.0, 80.0], "generator.camera.tilt_deg"),
    (("camera", "colour"), 1, "generator.camera.colour"),
    (("kinds", "office", "ceiling_m"), 20.0, "generator.kinds.office.ceiling_m"),
    (("kinds", "cave"), {}, "generator.kinds.cave"),
    (("tags", "plan_hz"), [1000.0, -5.0], "generator.tags.plan_hz"),
    (("luminaires",), {"positions_m": [[1.0, 2.0]]}, "positions_m"),
    (("splits",), {"train": 0.5}, "generator.splits"),
    (("surfaces", "count"), -1, "generator.surfaces.count"),
    (("surfaces", "texture"), "plaid", "generator.surfaces.texture"),
    (("surfaces", "period_m"), {"log": [0.0, 0.1]}, "generator.surfaces.period_m"),
    (("surfaces", "colour"), "red", "generator.surfaces.colour"),
    (("surfaces",), 3, "generator.surfaces"),
    (("camera", "aim"), "down", "generator.camera.aim"),
    (("camera", "across_tilt_deg"), [60.0, 150.0], "generator.camera.across_tilt_deg"),
])
def test_bad_configs_name_the_key(path, value, fragment):
    raw = tiny_raw()
    table = raw["generator"]
    for key in path[:-1]:
        table = table.setdefault(key, {})
    table[path[-1]] = value
    with pytest.raises(ParameterError) as err:
        population_config_from_dict(raw)
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_image_count_is_bounded_before_any_work():
    with pytest.raises(ParameterError, match="at most 1000000 images"):
        population_config_from_dict(tiny_raw(rooms=1000, views_per_room=1000, images_per_view=2))


@pytest.mark.parametrize(("key", "value"), [("preset", "nokia3310"), ("isp", "instagram")])
def test_unknown_cameras_and_isps_are_refused_before_any_draw(key, value):
    raw = tiny_raw()
    raw["generator"]["camera"][key] = value
    with pytest.raises(ParameterError, match=f"generator.camera.{key}='{value}'"):
        population_config_from_dict(raw)
