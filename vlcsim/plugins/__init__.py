"""Mitsuba plugins for rolling-shutter rendering, registered per variant by :func:`register_plugins`.

``vlc_rolling_shutter`` (sensor) and ``vlc_led`` (texture) work together: the sensor gives every ray
the time ``(row + ½)·τ_row`` of its sensor row (relative to the frame start), and the LED texture
multiplies the LED's radiance by ``scale · table[row]``, where the host fills ``table`` with the
exact mean of the LED's waveform over each row's exposure window (float64 on the host, see
:mod:`vlcsim.waveforms`). Light reflected by the room keeps the ray's time, so reflections are
modulated too. Mitsuba's ray time is float32: keeping it frame-relative keeps the row exact.
"""

from __future__ import annotations

import numpy as np

_REGISTERED: set[str] = set()
_CREATED: list = []


def created_instances() -> list:
    """Plugin instances created since the last call (in creation order); clears the list."""
    out = list(_CREATED)
    _CREATED.clear()
    return out


def register_plugins(mi) -> None:
    """Register ``vlc_led`` and ``vlc_rolling_shutter`` for the current variant (idempotent)."""
    if mi.variant() in _REGISTERED:
        return
    led, sensor = _make_classes(mi)
    mi.register_texture("vlc_led", lambda props: led(props))
    mi.register_sensor("vlc_rolling_shutter", lambda props: sensor(props))
    _REGISTERED.add(mi.variant())


def _make_classes(mi):
    import drjit as dr

    class LedTexture(mi.Texture):
        """Emissive texture of a modulated LED.

        .. code-block:: xml

            <emitter type="area">
                <texture type="vlc_led" name="radiance">
                    <string name="led_id" value="A"/>
                    <rgb name="radiance" value="20, 20, 20"/>   <!-- W·sr⁻¹·m⁻² at m = 1 -->
                    <string name="waveform" value="square"/>
                    <float name="frequency_hz" value="1000"/>
                    <float name="duty" value="0.5"/>
                    <float name="phase_rad" value="0"/>
                </texture>
            </emitter>

        Waveform properties are those of :func:`vlcsim.waveforms.waveform_from_dict` (``bits`` as a
        string of 0/1, ``frequencies_hz``/``symbols`` as comma-separated lists).
        """

        def __init__(self, props):
            super().__init__(props)
            from vlcsim.scene import waveform_spec_from_properties

            self.led_id = props.get("led_id", props.id())
            self.radiance = props.get_emissive_texture("radiance")
            names = [n for n in props.keys() if n not in ("led_id", "radiance")]
            self.waveform_spec = waveform_spec_from_properties({n: props.get(n) for n in names})
            self.scale = dr.opaque(mi.Float, 1.0)
            self.table = dr.opaque(mi.Float, 1.0, 1)
            self.row_time_s = dr.opaque(mi.Float, 1.0)
            _CREATED.append(self)

        def set_rows(self, *, table: np.ndarray, scale: float, row_time_s: float) -> None:
            """Upload the per-row window means, the overall scale and τ_row (opaque: no recompile)."""
            self.table = mi.Float(np.asarray(table, dtype=np.float32))
            dr.make_opaque(self.table)
            self.scale = dr.opaque(mi.Float, float(scale))
            self.row_time_s = dr.opaque(mi.Float, float(row_time_s))

        def _factor(self, si, active):
            row = mi.UInt32(dr.clip(dr.floor(si.time / self.row_time_s), 0,
                                    dr.width(self.table) - 1))
            return self.scale * dr.gather(mi.Float, self.table, row, active)

        def eval(self, si, active=True):
            return self.radiance.eval(si, active) * self._factor(si, active)

        def sample_spectrum(self, si, sample, active=True):
            wavelengths, weight = self.radiance.sample_spectrum(si, sample, active)
            return wavelengths, weight * self._factor(si, active)

        def mean(self):
            return self.radiance.mean()

        def is_spatially_varying(self):
            return self.radiance.is_spatially_varying()

        def to_string(self):
            return f"LedTexture[led_id={self.led_id}, waveform={self.waveform_spec}]"

    class RollingShutterSensor(mi.Sensor):
        """Pinhole camera with OpenCV intrinsics whose rows are exposed one after another.

        .. code-block:: xml

            <sensor type="vlc_rolling_shutter">
                <float name="fx" value="554"/> <float name="fy" value="554"/>   <!-- pixels -->
                <float name="cx" value="319.5"/> <float name="cy" value="239.5"/>
                <transform name="to_world"><lookat origin="…" target="…" up="…"/></transform>
                <film type="hdrfilm"> … <rfilter type="box"/> </film>
            </sensor>

        ``to_world`` follows Mitsuba's camera convention (looks along +z, +y up); pixel centres are
        at integer OpenCV coordinates. The host may upload one camera pose per row
        (:meth:`set_row_poses`) for a camera that moves during readout, and a row offset
        (:meth:`set_row_offset`) so a one-row crop renders any row without recompiling.
        """

        def __init__(self, props):
            super().__init__(props)
            size = self.film().size()
            self.fx = props.get("fx", float(size[0]))
            self.fy = props.get("fy", self.fx)
            self.cx = props.get("cx", (size[0] - 1) / 2)
            self.cy = props.get("cy", (size[1] - 1) / 2)
            to_world = props.get("to_world", mi.ScalarTransform4f())
            # Mitsuba camera (x left, y up, z forward) → OpenCV camera (x right, y down, z forward).
            flip = np.diag([-1.0, -1.0, 1.0, 1.0])
            self.world_from_camera = np.asarray(to_world.matrix, dtype=np.float64) @ flip
            self.row_time_s = dr.opaque(mi.Float, 1.0)
            self.row_offset = dr.opaque(mi.UInt32, 0)
            self.set_row_poses(np.broadcast_to(self.world_from_camera, (1, 4, 4)))
            _CREATED.append(self)

        def set_row_poses(self, world_from_camera: np.ndarray) -> None:
            """Upload ``(rows, 4, 4)`` OpenCV-convention poses, one per row (or one for all)."""
            m = np.asarray(world_from_camera, dtype=np.float32)[:, :3, :4]
            self.pose_table = mi.Float(np.ascontiguousarray(m.reshape(-1)))
            dr.make_opaque(self.pose_table)
            self.pose_rows = m.shape[0]

        def set_row_offset(self, row: int) -> None:
            """Add ``row`` to every sample's row (row-by-row rendering with a one-row crop)."""
            self.row_offset = dr.opaque(mi.UInt32, int(row))

        def set_row_time(self, row_time_s: float) -> None:
            """τ_row used for the ray time ``(row + ½)·τ_row``."""
            self.row_time_s = dr.opaque(mi.Float, float(row_time_s))

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            film = self.film()
            offset = mi.ScalarVector2f(film.crop_offset())
            crop = mi.ScalarVector2f(film.crop_size())
            p = offset + sample2 * crop
            row = mi.UInt32(dr.floor(p.y)) + self.row_offset
            v = mi.Float(row) + (p.y - dr.floor(p.y)) - 0.5
            local = mi.Vector3f((p.x - 0.5 - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
            index = dr.minimum(row, self.pose_rows - 1) * 12
            m = [dr.gather(mi.Float, self.pose_table, index + k, active) for k in range(12)]
            d = dr.normalize(mi.Vector3f(
                m[0] * local.x + m[1] * local.y + m[2] * local.z,
                m[4] * local.x + m[5] * local.y + m[6] * local.z,
                m[8] * local.x + m[9] * local.y + m[10] * local.z))
            o = mi.Point3f(m[3], m[7], m[11])
            ray_time = (mi.Float(row) + 0.5) * self.row_time_s
            if mi.is_spectral:  # the film's response (e.g. specfilm's channels) picks λ
                wavelengths, weight = self.sample_wavelengths(
                    dr.zeros(mi.SurfaceInteraction3f), sample1, active)
            else:
                wavelengths, weight = [], mi.Spectrum(1.0)
            return mi.Ray3f(o, d, ray_time, wavelengths), weight

        def sample_ray_differential(self, time, sample1, sample2, sample3, active=True):
            ray, weight = self.sample_ray(time, sample1, sample2, sample3, active)
            return mi.RayDifferential3f(ray), weight

        def bbox(self):
            o = self.world_from_camera[:3, 3]
            return mi.ScalarBoundingBox3f(o, o)

        def to_string(self):
            return f"RollingShutterSensor[fx={self.fx}, fy={self.fy}, cx={self.cx}, cy={self.cy}]"

    return LedTexture, RollingShutterSensor
