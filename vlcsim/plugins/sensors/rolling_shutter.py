"""``vlc_rolling_shutter``: a pinhole camera with OpenCV intrinsics whose rows expose one by one.

.. code-block:: xml

    <sensor type="vlc_rolling_shutter">
        <float name="fx" value="554"/> <float name="fy" value="554"/>   <!-- pixels -->
        <float name="cx" value="319.5"/> <float name="cy" value="239.5"/>
        <transform name="to_world"><lookat origin="…" target="…" up="…"/></transform>
        <film type="hdrfilm"> … <rfilter type="box"/> </film>
    </sensor>

Every ray gets the time ``(row + ½)·τ_row`` of its sensor row, relative to the frame start:
Mitsuba's ray time is float32, and keeping it frame-relative keeps the row exact. The
``vlc_led`` texture reads the row back from that time. ``to_world`` follows Mitsuba's camera
convention (looks along +z, +y up); pixel centres are at integer OpenCV coordinates. The host may
upload one camera pose per row (:meth:`set_row_poses`) for a camera that moves during readout, and
a row offset (:meth:`set_row_offset`) so a crop of the first rows renders any rows without
recompiling. Motion blur in one pass: with ``S`` poses per row (``(rows, S, 4, 4)``, at the
centres of S equal slices of the row's exposure) each ray takes the pose of the slice its time
sample falls in; that needs an open shutter, ``<float name="shutter_close" value="1"/>``
(:func:`vlcsim.scene.load_scene` adds it with ``motion_blur=True``), so that Mitsuba draws the
ray's time uniformly in [0, 1). The ray time handed on is still the row's (the LED's exposure
window is integrated exactly by ``vlc_led``). The film must use a ``box`` reconstruction filter
(checked by :mod:`vlcsim.scene`): a wider filter would spread a sample, hence a row's exposure
window, over neighbouring rows.

As for ``vlc_led``, the class derives from the variant's ``mi.Sensor`` and is defined per variant by
:func:`rolling_shutter_class`. A loaded instance is ``mi_scene.sensors()[0]`` (Mitsuba returns the
Python object).
"""

from __future__ import annotations

import numpy as np

PLUGIN_NAME = "vlc_rolling_shutter"
_CLASSES: dict[str, type] = {}  # variant name → class


def rolling_shutter_class(mi) -> type:
    """The ``vlc_rolling_shutter`` sensor class for Mitsuba's current variant (defined once)."""
    variant = mi.variant()
    if variant not in _CLASSES:
        _CLASSES[variant] = _define(mi)
    return _CLASSES[variant]


def _define(mi) -> type:
    import drjit as dr

    class RollingShutterSensor(mi.Sensor):
        """``vlc_rolling_shutter`` for one variant (see the module docstring)."""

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
            self.set_row_time(1.0)
            self.set_row_offset(0)
            self.set_row_poses(np.broadcast_to(self.world_from_camera, (1, 4, 4)))

        def set_row_poses(self, world_from_camera: np.ndarray) -> None:
            """Upload ``(rows, 4, 4)`` OpenCV-convention poses, one per row (or one for all), or
            ``(rows, S, 4, 4)``: S per row's exposure (motion blur, see the module docstring)."""
            m = np.asarray(world_from_camera, dtype=np.float32)
            m = (m[:, None] if m.ndim == 3 else m)[..., :3, :4]
            self.pose_table = mi.Float(np.ascontiguousarray(m.reshape(-1)))
            dr.make_opaque(self.pose_table)
            self.pose_rows, self.pose_samples = m.shape[:2]

        def set_row_offset(self, row: int) -> None:
            """Add ``row`` to every sample's row (rendering rows through a crop of the first ones)."""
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
            index = dr.minimum(row, self.pose_rows - 1) * (12 * self.pose_samples)
            if self.pose_samples > 1:
                slot = dr.minimum(mi.UInt32(dr.floor(time * self.pose_samples)),
                                  self.pose_samples - 1)
                index += slot * 12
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

    return RollingShutterSensor
