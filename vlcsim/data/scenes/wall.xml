<?xml version="1.0" encoding="utf-8"?>
<!-- wall: a wall papered with horizontal stripes (textures/wallpaper-v3.png, made by vlcsim.textures) whose
     spatial frequency falls near the tag in the row spectrum (thesis Fig. 3.4: 800 Hz tag, ~290 Hz pattern);
     one 800 Hz LED panel on the ceiling between the camera and the wall, out of view, lights it; the camera
     faces the wall fronto-parallel from 1.0 m. Optional uniform ambient light ($ambient, W sr^-1 m^-2). -->
<scene version="3.0.0">
    <default name="width" value="160"/>
    <default name="height" value="120"/>
    <default name="spp" value="16"/>
    <default name="fx" value="135.6"/>
    <default name="fy" value="135.6"/>
    <default name="cx" value="79.5"/>
    <default name="cy" value="59.5"/>
    <default name="max_depth" value="4"/>
    <default name="ambient" value="0"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="vlc_rolling_shutter">
        <float name="fx" value="$fx"/>
        <float name="fy" value="$fy"/>
        <float name="cx" value="$cx"/>
        <float name="cy" value="$cy"/>
        <transform name="to_world">
            <lookat origin="0, 0, 1.5" target="0, 1, 1.5" up="0, 0, 1"/>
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

    <shape type="rectangle" id="wall">
        <transform name="to_world">
            <scale x="1.5" y="1.5"/>
            <rotate x="1" angle="90"/>
            <translate x="0" y="1" z="1.5"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/wallpaper-v3.png"/>
                <string name="filter_type" value="bilinear"/>
            </texture>
        </bsdf>
    </shape>

    <shape type="rectangle" id="led_tag">
        <transform name="to_world">
            <scale x="0.1" y="0.1"/>
            <rotate x="1" angle="180"/>
            <translate x="0" y="0.5" z="2.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="tag"/>
                <rgb name="radiance" value="300"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="800"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="0.0"/>
            </texture>
        </emitter>
    </shape>

    <emitter type="constant" id="ambient">
        <rgb name="radiance" value="$ambient"/>
    </emitter>
</scene>
