"""Scene XML for tests, written once: the parameter defaults, the path integrator and the
``vlc_rolling_shutter`` sensor with its box-filtered film, around the shapes a test declares."""

from __future__ import annotations


def rolling_shutter_scene(shapes: str, *, width: int, height: int, spp: int, fx: float,
                          max_depth: int = 1, origin: str = "0, 0, 0", target: str = "0, 0, 1",
                          up: str = "0, 1, 0", float32: bool = True) -> str:
    """A scene: a ``width``×``height`` rolling-shutter camera (``fx = fy``, centred principal
    point) at ``origin`` looking at ``target``, then ``shapes`` (XML); ``float32`` keeps the film
    at float32 RGB."""
    film_format = ('<string name="pixel_format" value="rgb"/>'
                   '<string name="component_format" value="float32"/>') if float32 else ""
    return f"""<?xml version="1.0" encoding="utf-8"?>
<scene version="3.0.0">
    <default name="width" value="{width}"/> <default name="height" value="{height}"/>
    <default name="spp" value="{spp}"/> <default name="fx" value="{fx:g}"/>
    <default name="fy" value="{fx:g}"/>
    <default name="cx" value="{(width - 1) / 2:g}"/> <default name="cy" value="{(height - 1) / 2:g}"/>
    <default name="max_depth" value="{max_depth}"/>
    <integrator type="path"><integer name="max_depth" value="$max_depth"/></integrator>
    <sensor type="vlc_rolling_shutter">
        <float name="fx" value="$fx"/> <float name="fy" value="$fy"/>
        <float name="cx" value="$cx"/> <float name="cy" value="$cy"/>
        <transform name="to_world"><lookat origin="{origin}" target="{target}" up="{up}"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$width"/>
            <integer name="height" value="$height"/><rfilter type="box"/>{film_format}</film>
    </sensor>
{shapes}
</scene>
"""
