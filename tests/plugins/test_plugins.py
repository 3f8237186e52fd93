"""vlcsim.plugins: registration per variant, and instances reached through the loaded scene."""

import numpy as np
import pytest

import vlcsim.plugins as plugins
from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.plugins.textures.vlc_led import waveform_spec_from_properties
from vlcsim.scene import load_scene
from vlcsim.variant import mitsuba


@pytest.fixture(scope="module")
def office():
    return load_scene("office", camera=get_preset("iphone6").scaled(32), spp=1)


def test_registration_is_idempotent_and_per_variant():
    mi = mitsuba()
    plugins.register_plugins(mi)
    plugins.register_plugins(mi)
    assert mi.variant() in plugins._REGISTERED
    assert plugins.led_texture_class(mi) is plugins.led_texture_class(mi)
    assert not hasattr(plugins, "created_instances") and not hasattr(plugins, "_CREATED")


def test_sensor_is_the_scenes_own_sensor(office):
    mi = mitsuba()
    sensor = office.mi_scene.sensors()[0]
    assert isinstance(sensor, plugins.rolling_shutter_class(mi))
    assert sensor is office.sensor


def test_led_textures_are_found_by_led_id_with_their_shapes(office):
    mi = mitsuba()
    found = plugins.led_textures(mi, office.mi_scene)
    assert {k: shape for k, (shape, _) in found.items()} == {
        "A": "led_A", "B": "led_B", "C": "led_C", "D": "led_D"}
    assert all(found[k][1] is office.textures[k] for k in found)


def test_found_texture_drives_the_render(office):
    """Scaling the found textures to 0 leaves only the window's light; doubling them adds the same
    LED light again (light transport is linear in the LEDs' radiance)."""
    mi = mitsuba()
    textures = [tex for _, tex in plugins.led_textures(mi, office.mi_scene).values()]

    def image(scale):
        for tex in textures:
            tex.set_rows(table=np.ones(1), scale=scale, row_time_s=1.0)
        return np.array(mi.render(office.mi_scene, seed=3, spp=1), dtype=np.float64)

    dark, one, two = image(0.0), image(1.0), image(2.0)
    assert one.mean() > 2 * dark.mean()
    np.testing.assert_allclose(two - dark, 2 * (one - dark), rtol=1e-4, atol=1e-4)


def test_waveform_properties_from_strings():
    assert waveform_spec_from_properties({"waveform": "ook", "bits": "1011",
                                          "symbol_rate_hz": 400.0})["bits"] == [1, 0, 1, 1]
    spec = waveform_spec_from_properties({"waveform": "fsk", "symbols": "0,1",
                                          "frequencies_hz": "300, 600", "symbol_rate_hz": 50.0})
    assert spec["frequencies_hz"] == [300.0, 600.0] and spec["symbols"] == [0, 1]
    with pytest.raises(ParameterError, match="bits"):
        waveform_spec_from_properties({"waveform": "ook", "bits": "10x1", "symbol_rate_hz": 4.0})
