<?xml version="1.0" encoding="utf-8"?>
<!-- reflection: the camera, 1.2 m above a glossy floor, looks down at the specular reflection of a
     ceiling LED panel (3 m up); the LED itself is far out of view. Ambient light: $ambient. -->
<scene version="3.0.0">
    <default name="width" value="160"/>
    <default name="height" value="120"/>
    <default name="spp" value="16"/>
    <default name="fx" value="135.6"/>
    <default name="fy" value="135.6"/>
    <default name="cx" value="79.5"/>
    <default name="cy" value="59.5"/>
    <default name="max_depth" value="4"/>
    <default name="ambient" value="0.05"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="vlc_rolling_shutter">
        <float name="fx" value="$fx"/>
        <float name="fy" value="$fy"/>
        <float name="cx" value="$cx"/>
        <float name="cy" value="$cy"/>
        <transform name="to_world">
            <lookat origin="1, 0, 1.2" target="0.7143, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
            <string name="pixel_format" value="rgb"/>
            <string name="component_format" value="float32"/>
        </film>
    </sensor>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale x="5" y="5"/>
        </transform>
        <bsdf type="roughplastic">
            <float name="alpha" value="0.05"/>
            <rgb name="diffuse_reflectance" value="0.2"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="led_ceiling">
        <transform name="to_world">
            <scale x="0.15" y="0.15"/>
            <rotate x="1" angle="180"/>
            <translate x="0" y="0" z="3"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="ceiling"/>
                <rgb name="radiance" value="150"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="1500"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="0.0"/>
            </texture>
        </emitter>
    </shape>

    <emitter type="constant" id="ambient">
        <rgb name="radiance" value="$ambient"/>
    </emitter>
</scene>
