"""``vlc_led``: the emissive texture of a modulated LED.

.. code-block:: xml

    <shape type="rectangle" id="led_A">
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="A"/>
                <rgb name="radiance" value="60"/>   <!-- declared radiance, see below -->
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="600"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="0"/>
            </texture>
        </emitter>
    </shape>

**Declared radiance** ``V`` (W·sr⁻¹·m⁻² per camera channel, at modulation m = 1): the radiance an
image of the LED reads, channel by channel, when the LED fills a pixel. In an RGB variant every
channel reads ``V_c``. In a spectral variant the LED's SPD sets the colour and is scaled so that the
mean of the three rendered raw-camera channels is the mean of ``V`` (see
:meth:`vlcsim.spectral.SpectralCamera.led_spectrum`); both variants thus render the same level.

Waveform properties are those of :func:`vlcsim.waveforms.waveform_from_dict` (``bits`` as a string
of 0/1, ``frequencies_hz``/``symbols`` as comma-separated lists).

Luminaire properties (:mod:`vlcsim.luminaire`, all optional): ``beam`` (``lambertian``, ``cosn``
with ``beam_n``, ``dome``, ``table`` with ``beam_table="θ:I, …"``; ``beam_file`` is read by the
scene loader), the diffuser profile ``edge``, ``skirt``, ``skirt_level``, ``skirt_length``,
``hot_spots="x,y,σ,a; …"``, and the photometric level ``intensity_cd``/``flux_lm`` with ``spd``
(the scene loader turns those into ``gain``, :meth:`set_gain`). The texture then returns
``V · gain · p(x) · b(cos θ)``: ``x`` from ``si.uv`` (disc: ``u`` is the radius, ``v`` the
angle/2π; rectangle: ``(2u − 1, 2v − 1)``), ``cos θ = si.wi.z`` — the direction towards the
viewer in the shape's frame for rays that hit the LED (camera rays, BSDF-sampled paths). A dome
(``luminaire_shape="sphere"``: a disc the scene turns towards the camera, its silhouette) has
``cos θ = ⟨world wi, beam_axis⟩`` and ``b = I(θ)/I(0)`` (:mod:`vlcsim.luminaire`). For
emitter sampling (next-event estimation) Mitsuba 3.9 passes ``si.wi = (0, 0, 1)`` whatever the
receiver (measured), so light *reflected* off the room sees the on-axis radiance there; the
direct view of an LED, what a camera images, is exact.

At render time the texture multiplies ``V`` by ``scale · table[row]``, ``row = ⌊t/τ_row⌋`` from the
ray time the ``vlc_rolling_shutter`` sensor gives each ray; the host fills ``table`` with the exact
window means of the waveform. Light reflected by the room keeps the ray's time, so reflections are
modulated too.

The class derives from ``mi.Texture``, a different Python type in every Mitsuba variant, so it can
only be defined once a variant is set: :func:`led_texture_class` defines it for the current variant
(once per variant) and :func:`vlcsim.plugins.register_plugins` registers it. Loaded instances are
found through the scene graph (:func:`led_textures`), not a global list.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from vlcsim import luminaire as lum
from vlcsim.errors import ParameterError
from vlcsim.waveforms import WAVEFORMS, waveform_from_dict

PLUGIN_NAME = "vlc_led"
_CLASSES: dict[str, type] = {}  # variant name → class


def waveform_spec_from_properties(props: dict) -> dict:
    """Waveform dict from texture properties: the kind's list fields (``Waveform.list_fields``)
    given as strings such as ``"1, 0, 1"``, or binary digits ``"1011"`` for an integer field."""
    spec = {"kind": props.get("waveform", "square")}
    cls = WAVEFORMS.get(spec["kind"])
    list_fields = getattr(cls, "list_fields", {})
    for name, value in props.items():
        if name == "waveform" or name in lum.KEYS:
            continue
        kind = list_fields.get(name)
        if kind is not None and isinstance(value, str):
            compact = kind is int and "," not in value and set(value.strip()) <= {"0", "1"}
            items = list(value.strip()) if compact else value.split(",")
            try:
                value = [kind(v) for v in items if v.strip()]
            except ValueError:
                raise ParameterError(name, value, "a list of numbers (e.g. '1011' or '1, 0, 1')") \
                    from None
        spec[name] = value
    waveform_from_dict(spec)  # validate now, with the parameter's name in the error
    return spec


def led_texture_class(mi) -> type:
    """The ``vlc_led`` texture class for Mitsuba's current variant (defined once per variant)."""
    variant = mi.variant()
    if variant not in _CLASSES:
        _CLASSES[variant] = _define(mi)
    return _CLASSES[variant]


def led_textures(mi, mi_scene) -> dict:
    """``{led_id: (shape_id, texture)}`` of every ``vlc_led`` in a loaded scene.

    Found with :func:`mitsuba.traverse`: each texture declares its parameters, and the scene
    parameters keep the object that declared them (``properties[key][2]``) under the key
    ``"<shape id>.emitter.radiance.<name>"``.
    """
    cls = led_texture_class(mi)
    found = {}
    for key, (_, _, node, _) in mi.traverse(mi_scene).properties.items():
        if isinstance(node, cls) and key.endswith(".table"):
            found[node.led_id] = (key.split(".emitter.")[0], node)
    return found


def _define(mi) -> type:
    import drjit as dr

    ops = SimpleNamespace(exp=dr.exp, sqrt=dr.sqrt, maximum=dr.maximum, minimum=dr.minimum,
                          abs=dr.abs, select=dr.select, floor=dr.floor, size=dr.width,
                          index=mi.UInt32, gather=lambda table, i: dr.gather(mi.Float, table, i))

    class LedTexture(mi.Texture):
        """``vlc_led`` for one variant (see the module docstring)."""

        def __init__(self, props):
            super().__init__(props)
            self.led_id = props.get("led_id", props.id())
            self.radiance = props.get_emissive_texture("radiance")
            names = [n for n in props.keys() if n not in ("led_id", "radiance")]
            values = {n: props.get(n) for n in names}
            self.waveform_spec = waveform_spec_from_properties(values)
            self.luminaire = lum.from_properties({n: v for n, v in values.items() if n in lum.KEYS})
            self.dome = self.luminaire.shape == "sphere"
            self.beam_table = mi.Float(self.luminaire.beam.factor_table(flat=not self.dome)
                                       .astype(np.float32))
            self.beam_axis = mi.Vector3f(*self.luminaire.beam_axis)
            self.disk = self.luminaire.shape in ("disk", "sphere")
            self.set_rows(table=np.ones(1), scale=1.0, row_time_s=1.0)
            self.set_gain(1.0)

        def set_gain(self, gain: float) -> None:
            """Photometric gain on the declared radiance (set by the scene loader; opaque)."""
            self.gain = dr.opaque(mi.Float, float(gain))

        def set_rows(self, *, table: np.ndarray, scale: float, row_time_s: float) -> None:
            """Upload the per-row window means, the overall scale and τ_row (opaque: no recompile)."""
            self.table = mi.Float(np.asarray(table, dtype=np.float32))
            dr.make_opaque(self.table)
            self.scale = dr.opaque(mi.Float, float(scale))
            self.row_time_s = dr.opaque(mi.Float, float(row_time_s))

        def traverse(self, callback):
            flags = mi.ParamFlags.NonDifferentiable
            callback.put("table", self.table, flags)
            callback.put("scale", self.scale, flags)

        def _factor(self, si, active):
            row = mi.UInt32(dr.clip(dr.floor(si.time / self.row_time_s), 0,
                                    dr.width(self.table) - 1))
            factor = self.scale * self.gain * dr.gather(mi.Float, self.table, row, active)
            if self.dome:
                cos_theta = dr.dot(si.to_world(si.wi), self.beam_axis)
                factor *= lum.beam_factor(cos_theta, self.beam_table, ops=ops)
            elif self.luminaire.beam.kind != "lambertian":
                factor *= lum.beam_factor(si.wi.z, self.beam_table, ops=ops)
            if not self.luminaire.profile.uniform:
                if self.disk:
                    phi = dr.two_pi * si.uv.y
                    x, y = si.uv.x * dr.cos(phi), si.uv.x * dr.sin(phi)
                else:
                    x, y = 2 * si.uv.x - 1, 2 * si.uv.y - 1
                factor *= lum.profile_value(x, y, self.luminaire.profile, disk=self.disk, ops=ops)
            return factor

        def eval(self, si, active=True):
            return self.radiance.eval(si, active) * self._factor(si, active)

        def sample_spectrum(self, si, sample, active=True):
            wavelengths, weight = self.radiance.sample_spectrum(si, sample, active)
            return wavelengths, weight * self._factor(si, active)

        def mean(self):
            return self.radiance.mean()

        def is_spatially_varying(self):
            return self.radiance.is_spatially_varying() or not self.luminaire.trivial

        def to_string(self):
            return f"LedTexture[led_id={self.led_id}, waveform={self.waveform_spec}]"

    return LedTexture
