<?xml version="1.0" encoding="utf-8"?>
<!-- office: a 4 x 4 x 3 m room (x, y in [0, 4] m, z up), a 2 x 2 grid of 0.3 m square LED
     panels (60 W sr^-1 m^-2, about 2e4 cd/m2) on the ceiling at distinct square-wave frequencies
     (600/900/1200/1500 Hz: below the row Nyquist down to 120-row images), an unmodulated window as ambient light,
     and a phone camera 1.2 m above the floor at the room centre looking straight up. -->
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
            <lookat origin="2, 2, 1.2" target="2, 2, 3" up="0, 1, 0"/>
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
            <scale x="2" y="2"/>
            <translate x="2" y="2" z="0"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.3"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="ceiling">
        <transform name="to_world">
            <scale x="2" y="2"/>
            <rotate x="1" angle="180"/>
            <translate x="2" y="2" z="3"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="wall_x0">
        <transform name="to_world">
            <scale x="1.5" y="2"/>
            <rotate y="1" angle="90"/>
            <translate x="0" y="2" z="1.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="wall_x4">
        <transform name="to_world">
            <scale x="1.5" y="2"/>
            <rotate y="1" angle="-90"/>
            <translate x="4" y="2" z="1.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="wall_y0">
        <transform name="to_world">
            <scale x="2" y="1.5"/>
            <rotate x="1" angle="-90"/>
            <translate x="2" y="0" z="1.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="wall_y4">
        <transform name="to_world">
            <scale x="2" y="1.5"/>
            <rotate x="1" angle="90"/>
            <translate x="2" y="4" z="1.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="window">
        <transform name="to_world">
            <scale x="0.5" y="0.5"/>
            <rotate x="1" angle="-90"/>
            <translate x="2" y="0.01" z="1.6"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="4"/>
        </emitter>
    </shape>

    <shape type="rectangle" id="led_A">
        <transform name="to_world">
            <scale x="0.15" y="0.15"/>
            <rotate x="1" angle="180"/>
            <translate x="1.4" y="1.4" z="2.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="A"/>
                <rgb name="radiance" value="60"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="600"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="0.0"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="led_B">
        <transform name="to_world">
            <scale x="0.15" y="0.15"/>
            <rotate x="1" angle="180"/>
            <translate x="2.6" y="1.4" z="2.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="B"/>
                <rgb name="radiance" value="60"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="900"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="1.1"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="led_C">
        <transform name="to_world">
            <scale x="0.15" y="0.15"/>
            <rotate x="1" angle="180"/>
            <translate x="2.6" y="2.6" z="2.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="C"/>
                <rgb name="radiance" value="60"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="1200"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="2.3"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="led_D">
        <transform name="to_world">
            <scale x="0.15" y="0.15"/>
            <rotate x="1" angle="180"/>
            <translate x="1.4" y="2.6" z="2.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="D"/>
                <rgb name="radiance" value="60"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="1500"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="4.0"/>
            </texture>
        </emitter>
    </shape>
</scene>
