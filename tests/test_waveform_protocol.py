"""A new tag waveform is one class: a triangle wave defined here alone runs through the registry,
the render's row means and rate checks, the sweep's tone model and contrast metrics, and the
render command's overrides, none of which names it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.waveforms import WAVEFORMS, Square, Waveform, is_tag, tag_frequencies, waveform_from_dict

CAM = get_preset("generic640").scaled(80)  # 80×60


@pytest.fixture(scope="module")
def triangle():
    """The new waveform: ``g(u) = 1 − |2u − 1|``, a tag at ``frequency_hz``."""

    @dataclass(frozen=True)
    class Triangle(Waveform):
        frequency_hz: float
        phase_rad: float = 0.0
        kind = "test_triangle"
        is_tag = True
        tone_parameters = ("frequency_hz", "phase_rad")
        overrides = ("frequency_hz",)

        def __post_init__(self):
            if not self.frequency_hz > 0:
                raise ParameterError("frequency_hz", self.frequency_hz, "a value > 0 Hz")

        def _cycles(self, t_s):
            return np.asarray(t_s, np.float64) * self.frequency_hz + self.phase_rad / (2 * np.pi)

        @staticmethod
        def _g_integral(x):  # ∫_0^x g (cycles): u² up to ½, ½ − (1 − u)² after; ½ per cycle
            whole = np.floor(x)
            u = x - whole
            return 0.5 * whole + np.where(u < 0.5, u * u, 0.5 - (1 - u) ** 2)

        def integral(self, t_s):
            x0 = self._cycles(0.0)
            return (self._g_integral(self._cycles(t_s)) - self._g_integral(x0)) / self.frequency_hz

        def value(self, t_s):
            u = self._cycles(t_s) % 1.0
            return 1 - np.abs(2 * u - 1)

        @property
        def average(self):
            return 0.5

        @property
        def has_series(self):
            return True

        def fourier_coefficients(self, n):
            n = np.asarray(n, np.float64)
            return np.where(n % 2 == 1, -2 / (np.pi**2 * n**2), 0.0) + 0j

        @classmethod
        def from_overrides(cls, previous, led_id, *, frequency_hz=None, **_):
            return cls(frequency_hz or previous.tag_frequency_hz)

    yield Triangle
    WAVEFORMS.pop("test_triangle")


def test_registry_and_tag_queries(triangle):
    w = waveform_from_dict({"kind": "test_triangle", "frequency_hz": 300.0, "phase_rad": 0.2})
    assert type(w) is triangle and waveform_from_dict(w.to_dict()) == w
    assert is_tag(w) and tag_frequencies({"a": w, "b": Square(500.0)}) == {"a": 300.0, "b": 500.0}
    assert w.rates_hz == (("frequency_hz", 300.0),)
    assert w.with_tone(frequency_hz=400.0).frequency_hz == 400.0
    with pytest.raises(ParameterError, match="duty"):
        w.with_tone(duty=0.3)
    t = np.linspace(0.0, 0.02, 41)
    grids = [np.linspace(a, a + 1e-3, 20001) for a in t]  # the trapezoid rule: exact but at kinks
    np.testing.assert_allclose(w.mean(t, t + 1e-3), [
        np.trapezoid(w.value(x), x) / 1e-3 for x in grids], atol=1e-8)


def test_tone_model_sums_its_series(triangle):
    """The sweep's model of the row sequence from the waveform's own coefficients equals its
    exact window means within the truncation bound (sub-row exposure: harmonics alias)."""
    from vlcsim.sweep.tone_model import sampled_row_means, truncation_bound

    w = triangle(437.0, phase_rad=0.7)
    t = 1.3e-3 + np.arange(60) * CAM.row_time_s
    exposure = 0.4 * CAM.row_time_s
    model = sampled_row_means(w, t, exposure, harmonics=512)
    exact = w.mean(t, t + exposure)
    assert np.max(np.abs(model - exact)) < truncation_bound(437.0, exposure, 512)
    # A square wave's coefficients give a different sequence: the series is the waveform's own.
    assert np.max(np.abs(sampled_row_means(Square(437.0, phase_rad=0.7), t, exposure,
                                           harmonics=512) - exact)) > 0.1


def test_sweep_pipeline_and_contrast_model(triangle):
    """A sweep point with the triangle on the swept LED: its frequency is set by the sweep, the
    composed frame follows the exact row means, and the sampled model of its tone depth equals
    the noise-free radiance's at 1e-3."""
    from vlcsim.render import Basis
    from vlcsim.scene import parse_leds
    from vlcsim.sweep import config_from_dict
    from vlcsim.sweep.config import sweep_camera
    from vlcsim.sweep.metrics import contrast_model, contrast_radiance
    from vlcsim.sweep.pipeline import GroupSetup, PointContext, compose_point

    cfg = config_from_dict({
        "sweep": {"name": "t", "scene": "wall_plain", "camera": "generic640", "width": 80,
                  "height": 60, "led": "tag", "metrics": ["contrast_model"]},
        "axes": {"frequency_hz": [300.0, 500.0], "exposure_s": [1e-4, 2e-3]},
        "detect": {"roi": "frame"}})
    cam = sweep_camera(cfg)
    shape = (cam.height, cam.width, 3)
    leds = tuple(dataclasses.replace(x, waveform=triangle(100.0)) if x.led_id == "tag" else x
                 for x in parse_leds("wall_plain"))
    basis = Basis(leds={"tag": np.full(shape, 2.0, np.float32)},
                  ambient=np.full(shape, 0.5, np.float32), metadata={})
    setup = GroupSetup(key=(), basis=basis, leds=leds, camera=cam, world_from_camera=np.eye(4),
                       variant="")
    point = {"frequency_hz": 0.31 / cam.row_time_s, "exposure_s": 0.6 * cam.row_time_s,
             "t0_s": 1.3e-3}
    camera, timing, waveforms, radiance = compose_point(cfg, setup, point)
    assert type(waveforms["tag"]) is triangle
    assert waveforms["tag"].frequency_hz == point["frequency_hz"]
    ctx = PointContext(config=cfg, point=point, setup=setup, camera=camera, timing=timing,
                       waveforms=waveforms, radiance=radiance, sensor=None, detections=[],
                       threshold_db=14.0, seed=0)
    measured = contrast_radiance(ctx)
    assert measured > 0.05
    np.testing.assert_allclose(contrast_model(ctx), measured, rtol=1e-3)


def test_render_row_means_and_command_overrides(triangle):
    """``render`` with the triangle: every row's ratio to a constant LED is its exact row mean;
    the Nyquist check reads its rate; the render command's ``--waveform`` offers it."""
    from vlcsim.cli import build_parser
    from vlcsim.commands.render import override_waveforms
    from vlcsim.render import render, row_means, timing_for
    from vlcsim.scene import load_scene
    from vlcsim.waveforms import Constant

    scene = load_scene("wall_plain", camera=CAM, spp=4)
    timing = timing_for(CAM, exposure_s=2e-4)
    w = triangle(250.0, phase_rad=1.0)
    m = row_means(scene, timing, {"tag": w}, row_binning="video")["tag"]
    t = timing.row_windows()
    np.testing.assert_allclose(m, w.mean(t[:, 0], t[:, 1]), rtol=1e-12)
    kw = {"spp": 4, "seed": 1, "exposure_s": 2e-4, "row_binning": "video"}
    mod = render(scene, waveforms={"tag": w}, **kw).radiance
    const = render(scene, waveforms={"tag": Constant()}, **kw).radiance
    ratio = mod[..., 1].mean(axis=1) / const[..., 1].mean(axis=1)
    np.testing.assert_allclose(ratio, m, atol=0.02)  # same seed: correlated Monte Carlo noise
    with pytest.raises(ParameterError, match="tag.frequency_hz"):
        row_means(scene, timing, {"tag": triangle(0.6 / timing.row_time_s)})

    args = build_parser().parse_args(["render", "wall_plain", "--out", "x.exr", "--waveform",
                                      "test_triangle", "--frequency-hz", "321"])
    out = override_waveforms(scene.leds, waveform=args.waveform, frequency_hz=args.frequency_hz,
                             duty=None, bits=None, symbol_rate_hz=None)
    assert out == {"tag": triangle(321.0)}
    with pytest.raises(ParameterError, match="--duty"):
        override_waveforms(scene.leds, waveform="test_triangle", frequency_hz=321.0, duty=0.3)


def test_a_list_field_is_parsed_from_scene_xml_by_its_declaration():
    """The vlc_led plugin parses a kind's list fields from their XML strings as the class
    declares them (``list_fields``): no list of names in the plugin."""
    from vlcsim.plugins.textures.vlc_led import waveform_spec_from_properties

    @dataclass(frozen=True)
    class Steps(Waveform):
        levels: tuple
        step_s: float
        kind = "test_steps"
        list_fields: ClassVar[dict] = {"levels": float}

        @property
        def average(self) -> float:
            return float(np.mean(self.levels))

    try:
        spec = waveform_spec_from_properties({"waveform": "test_steps", "levels": "0.2, 1, 0.5",
                                              "step_s": 1e-3})
        assert spec["levels"] == [0.2, 1.0, 0.5]
        ook = waveform_spec_from_properties({"waveform": "ook", "bits": "1011",
                                             "symbol_rate_hz": 1000.0})
        assert ook["bits"] == [1, 0, 1, 1]
        fsk = waveform_spec_from_properties({"waveform": "fsk", "symbols": "0, 1, 1",
                                             "frequencies_hz": "800, 1200",
                                             "symbol_rate_hz": 100.0})
        assert fsk["symbols"] == [0, 1, 1] and fsk["frequencies_hz"] == [800.0, 1200.0]
        # one value is a one-element list
        assert waveform_spec_from_properties({"waveform": "test_steps", "levels": "1",
                                              "step_s": 1e-3})["levels"] == [1.0]
    finally:
        WAVEFORMS.pop("test_steps", None)
