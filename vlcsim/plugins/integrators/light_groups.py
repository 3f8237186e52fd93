"""``vlc_light_groups``: a path tracer whose image is split by the emitter the light comes from.

.. code-block:: xml

    <integrator type="vlc_light_groups">
        <integer name="max_depth" value="4"/>  <!-- longest path, as the path integrator's -->
        <integer name="rr_depth" value="5"/>   <!-- Russian roulette from this depth on -->
        <integer name="groups" value="5"/>     <!-- number of light groups (K LEDs + ambient) -->
    </integrator>

The estimator is Mitsuba's ``path`` integrator (next-event estimation, power-heuristic MIS with
BSDF sampling, Russian roulette from ``rr_depth``), with the same random numbers drawn in the same
order. What differs is where an emitted contribution goes: each of ``groups`` accumulators (a
``Spectrum``) receives the contributions of its emitters only, both the emission found by BSDF
sampling and the next-event estimate, and the groups come out as AOV channels ``g<i>.<c>`` (group
``i``, film channel ``c``: R, G, B, or Y in a mono variant) after the film's own channels, which
hold their sum. The group of a contribution is looked up from its emitter pointer:
:meth:`set_groups` takes the emitters of groups ``0 … groups − 2`` (the LEDs, one each), and every
other emitter (a window, an environment map) falls into the last group, the ambient light.

Sampling does not depend on how much light an emitter gives (emitter selection, area sampling,
MIS weights and Russian roulette see only pdfs and BSDF throughput), so group ``i`` is exactly the
render in which only group ``i`` emits, for the same paths: one trace gives all the basis images
that ``K + 1`` renders with the other emitters switched off would give.

The AOVs leave the sensor's ray weight out (Mitsuba applies it to the film's own channels
only); ``vlc_rolling_shutter``'s is 1 in RGB and mono variants. The loop is always symbolic (one
megakernel); the ``groups`` accumulators are a local buffer of each lane (``dr.alloc_local``),
so adding a contribution is one indexed read and write whatever the number of groups, and no
per-sample state is kept in memory.

Not supported: spectral and polarized variants (the groups are accumulated as raw film channels,
with no spectral-to-film conversion), ``hide_emitters``, participating media.

As for the other plugins, the class derives from the variant's ``mi.SamplingIntegrator`` and is
defined per variant by :func:`light_groups_class`; :func:`register` registers it (idempotent).
"""

from __future__ import annotations

import numpy as np

from vlcsim.errors import ParameterError

PLUGIN_NAME = "vlc_light_groups"
_CLASSES: dict[str, type] = {}  # variant name → class
_REGISTERED: set[str] = set()


def light_groups_class(mi) -> type:
    """The ``vlc_light_groups`` integrator class for Mitsuba's current variant (defined once)."""
    variant = mi.variant()
    if variant not in _CLASSES:
        if mi.is_spectral or mi.is_polarized:
            raise ParameterError("variant", variant, "an RGB or mono variant for the light-group "
                                 "integrator (spectral groups need the film's spectral response)")
        _CLASSES[variant] = _define(mi)
    return _CLASSES[variant]


def register(mi) -> None:
    """Register ``vlc_light_groups`` for ``mi``'s current variant (idempotent)."""
    if mi.variant() not in _REGISTERED:
        mi.register_integrator(PLUGIN_NAME, light_groups_class(mi))
        _REGISTERED.add(mi.variant())


def channel_names(groups: int, channels: int) -> list[str]:
    """AOV names ``g<i>.<c>`` of ``groups`` groups with ``channels`` film channels each."""
    suffix = "RGB" if channels == 3 else "Y"
    return [f"g{i}.{c}" for i in range(groups) for c in suffix]


def _define(mi) -> type:
    import drjit as dr

    channels = dr.size_v(mi.Spectrum)

    def mis_weight(pdf_a, pdf_b):
        """Power heuristic ``a²/(a² + b²)``, 0 where it is not finite."""
        a2, b2 = dr.square(pdf_a), dr.square(pdf_b)
        w = a2 / (a2 + b2)
        return dr.select(dr.isfinite(w), w, 0.0)

    class LightGroupsIntegrator(mi.SamplingIntegrator):
        """``vlc_light_groups`` for one variant (see the module docstring)."""

        def __init__(self, props):
            super().__init__(props)
            depth = props.get("max_depth", -1)
            if depth == 0 or depth < -1:
                raise ParameterError("max_depth", depth, "an integer >= 1, or -1 (no limit)")
            self.max_depth = 2**32 - 1 if depth == -1 else int(depth)
            self.rr_depth = int(props.get("rr_depth", 5))
            if self.rr_depth < 1:
                raise ParameterError("rr_depth", self.rr_depth, "an integer >= 1")
            self.groups = int(props.get("groups", 1))
            if self.groups < 1:
                raise ParameterError("groups", self.groups, "an integer >= 1")
            self.set_table(np.full(1, self.groups - 1, np.uint32))

        def set_groups(self, emitters: list) -> None:
            """Emitter ``emitters[i]`` (a loaded ``mi.Emitter``) in group ``i``, for ``i <
            groups − 1``; every other emitter in the last group."""
            if len(emitters) != self.groups - 1:
                raise ParameterError("emitters", len(emitters),
                                     f"{self.groups - 1} emitters (one per group but the last)")
            ids = [int(dr.reinterpret_array(mi.UInt32, mi.EmitterPtr(e))[0]) for e in emitters]
            if len(set(ids)) != len(ids):
                raise ParameterError("emitters", ids, "distinct emitters, one per group")
            table = np.full(max(ids, default=0) + 1, self.groups - 1, np.uint32)
            table[ids] = np.arange(len(ids), dtype=np.uint32)
            self.set_table(table)

        def set_table(self, table: np.ndarray) -> None:
            """Group of each emitter registry id (ids past the table's end: the last group);
            opaque, so that scenes of the same structure share one kernel."""
            self.group_of = mi.UInt32(np.asarray(table, np.uint32))
            dr.make_opaque(self.group_of)
            self.table_size = dr.opaque(mi.UInt32, len(table))

        def aov_names(self):
            return channel_names(self.groups, channels)

        def _group(self, emitter, active):
            """Group index of each lane's emitter: registry id → :attr:`group_of`, the last group
            for an id past the table (an emitter created after the LEDs, e.g. a window)."""
            index = dr.reinterpret_array(mi.UInt32, emitter)
            inside = index < self.table_size
            return dr.select(inside, dr.gather(mi.UInt32, self.group_of, index, active & inside),
                             self.groups - 1)

        def _add(self, acc, group, throughput, value, active):
            """``acc[group] += throughput·value`` where ``active``: one indexed read and write of
            the lane's local buffer of accumulators, whatever the number of groups."""
            acc.write(dr.fma(throughput, value, acc.read(group, active)), group, active)
            return acc

        def sample(self, scene, sampler, ray, medium=None, active=True):
            ctx = mi.BSDFContext()
            groups = self.groups
            ray = mi.Ray3f(ray)
            active = mi.Bool(active)
            state = (ray,
                     scene.ray_intersect_preliminary(ray, coherent=True, reorder=False,
                                                     active=active),
                     mi.Spectrum(1.0), mi.Float(1.0), mi.UInt32(0),
                     mi.Bool(scene.environment() is not None),
                     dr.zeros(mi.Interaction3f), mi.Float(1.0), mi.Bool(True), active, sampler,
                     dr.alloc_local(mi.Spectrum, groups, dr.zeros(mi.Spectrum)))

            def cond(ray, pi, throughput, eta, depth, valid_ray, prev_si, prev_pdf, prev_delta,
                     active, sampler, acc):
                return active

            def body(ray, pi, throughput, eta, depth, valid_ray, prev_si, prev_pdf, prev_delta,
                     active, sampler, acc):
                si = pi.compute_surface_interaction(ray, mi.RayFlags.All)

                # Emission found by BSDF sampling (or the camera ray), MIS against NEE.
                ds = mi.DirectionSample3f(scene, si, prev_si)
                em_pdf = scene.pdf_emitter_direction(prev_si, ds, ~prev_delta)
                emitted = ds.emitter.eval(si, prev_pdf > 0) * mis_weight(prev_pdf, em_pdf)
                acc = self._add(acc, self._group(ds.emitter, active), throughput, emitted,
                                mi.Bool(True))

                active_next = (depth + 1 < self.max_depth) & si.is_valid()
                bsdf = si.bsdf(ray)

                # Next-event estimation.
                active_em = active_next & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                ds, em_weight = scene.sample_emitter_direction(si, sampler.next_2d(), True,
                                                               active_em)
                active_em &= ds.pdf != 0
                wo = si.to_local(ds.d)
                sample_1, sample_2 = sampler.next_1d(), sampler.next_2d()
                bsdf_val, bsdf_pdf, bs, bsdf_weight = bsdf.eval_pdf_sample(ctx, si, wo, sample_1,
                                                                           sample_2)
                mis_em = dr.select(ds.delta, 1.0, mis_weight(ds.pdf, bsdf_pdf))
                acc = self._add(acc, self._group(ds.emitter, active_em), throughput,
                                bsdf_val * em_weight * mis_em, active_em)

                # BSDF sampling: the next vertex.
                ray = si.spawn_ray(si.to_world(bs.wo))
                throughput = throughput * bsdf_weight
                eta = eta * bs.eta
                valid_ray |= active & si.is_valid() & ~mi.has_flag(bs.sampled_type,
                                                                   mi.BSDFFlags.Null)
                prev_si = mi.Interaction3f(si)
                prev_pdf = bs.pdf
                prev_delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
                depth = dr.select(si.is_valid(), depth + 1, depth)

                # Russian roulette.
                throughput_max = dr.max(throughput)
                rr_prob = dr.minimum(throughput_max * dr.square(eta), 0.95)
                rr_active = depth >= self.rr_depth
                rr_continue = sampler.next_1d() < rr_prob
                throughput = dr.select(rr_active, throughput * dr.rcp(rr_prob), throughput)
                active = active_next & (~rr_active | rr_continue) & (throughput_max != 0)
                pi = scene.ray_intersect_preliminary(ray, coherent=False, reorder=True,
                                                     active=active)
                return (ray, pi, throughput, eta, depth, valid_ray, prev_si, prev_pdf,
                        prev_delta, active, sampler, acc)

            state = dr.while_loop(state, cond, body, mode="symbolic", label="vlc_light_groups")
            valid_ray, buffer = state[5], state[11]
            acc = [dr.select(valid_ray, buffer[i], 0.0) for i in range(groups)]
            total = acc[0]
            for a in acc[1:]:
                total = total + a
            aovs = [a[c] for a in acc for c in range(channels)]
            return total, valid_ray, aovs

        def to_string(self):
            return (f"LightGroupsIntegrator[max_depth={self.max_depth}, "
                    f"rr_depth={self.rr_depth}, groups={self.groups}]")

    return LightGroupsIntegrator
