"""Mitsuba plugins for rolling-shutter rendering, one per module, in packages named after the
Mitsuba plugin kinds:

* :mod:`vlcsim.plugins.sensors.rolling_shutter` — ``vlc_rolling_shutter`` (sensor);
* :mod:`vlcsim.plugins.textures.vlc_led` — ``vlc_led`` (emissive texture);
* :mod:`vlcsim.plugins.integrators.light_groups` — ``vlc_light_groups`` (integrator: every
  emitter's image in one trace; RGB and mono variants).

:func:`register_plugins` registers them for Mitsuba's current variant (idempotent);
:func:`vlcsim.scene.load_scene` calls it before loading a scene.
"""

from __future__ import annotations

from vlcsim.plugins.integrators.light_groups import register as register_light_groups
from vlcsim.plugins.sensors.rolling_shutter import PLUGIN_NAME as SENSOR_NAME
from vlcsim.plugins.sensors.rolling_shutter import rolling_shutter_class
from vlcsim.plugins.textures.vlc_led import PLUGIN_NAME as LED_NAME
from vlcsim.plugins.textures.vlc_led import led_texture_class, led_textures

__all__ = ["register_plugins", "rolling_shutter_class", "led_texture_class", "led_textures"]

_REGISTERED: set[str] = set()  # variants whose plugins Mitsuba already knows


def register_plugins(mi) -> None:
    """Register ``vlc_led``, ``vlc_rolling_shutter`` and (RGB and mono variants)
    ``vlc_light_groups`` for ``mi``'s current variant (idempotent)."""
    if mi.variant() in _REGISTERED:
        return
    mi.register_texture(LED_NAME, led_texture_class(mi))
    mi.register_sensor(SENSOR_NAME, rolling_shutter_class(mi))
    if not (mi.is_spectral or mi.is_polarized):
        register_light_groups(mi)
    _REGISTERED.add(mi.variant())
