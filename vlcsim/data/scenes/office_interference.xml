<?xml version="1.0" encoding="utf-8"?>
<!-- office_interference: the office (4 x 4 x 3 m room, four 0.3 m ceiling tag panels at 60 W sr^-1 m^-2,
     camera 1.2 m above the floor at the room centre looking up) with foreign lights that are not
     tags, in view and on the walls:
       F1 fluorescent strip on the ceiling between the panels (50 Hz mains, 3 ms phosphor: 100 Hz
          ripple and its harmonics);
       P1 PWM-dimmed LED downlight (0.24 m) on the ceiling at 1330 Hz, duty 0.35 (the measured foreign
          lights peaked at 1330-1635 Hz);
       P2 PWM-dimmed LED downlight on the ceiling at 18 kHz, duty 0.2 (aliased by row sampling);
       S1 a screen on wall x = 0 (60 Hz refresh ripple, 2400 Hz PWM backlight, about 300 cd/m2);
       T1 a triac-dimmed sconce on wall x = 4 (50 Hz, cut at 100 degrees).
     Tags A-D: 700 / 1150 / 1500 / 1850 Hz (below the row Nyquist down to 120-row images); the
     experiments replace them with a channel plan checked by vlcsim.detect.plans. -->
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
                <float name="frequency_hz" value="700"/>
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
                <float name="frequency_hz" value="1150"/>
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
                <float name="frequency_hz" value="1500"/>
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
                <float name="frequency_hz" value="1850"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="4.0"/>
            </texture>
        </emitter>
    </shape>
    <shape type="rectangle" id="fluorescent_F1">
        <transform name="to_world">
            <scale x="0.3" y="0.05"/>
            <rotate x="1" angle="180"/>
            <translate x="2.0" y="1.95" z="2.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="F1"/>
                <rgb name="radiance" value="40"/>
                <string name="waveform" value="fluorescent"/>
                <float name="mains_hz" value="50"/>
                <float name="persistence_s" value="0.003"/>
                <float name="phase_rad" value="0.0"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="downlight_P1">
        <transform name="to_world">
            <scale x="0.12" y="0.12"/>
            <rotate x="1" angle="180"/>
            <translate x="2.0" y="2.6" z="2.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="P1"/>
                <rgb name="radiance" value="60"/>
                <string name="waveform" value="pwm"/>
                <float name="pwm_hz" value="1330"/>
                <float name="duty" value="0.35"/>
                <float name="phase_rad" value="0.5"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="downlight_P2">
        <transform name="to_world">
            <scale x="0.08" y="0.08"/>
            <rotate x="1" angle="180"/>
            <translate x="1.4" y="2.0" z="2.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="P2"/>
                <rgb name="radiance" value="60"/>
                <string name="waveform" value="pwm"/>
                <float name="pwm_hz" value="18000"/>
                <float name="duty" value="0.2"/>
                <float name="phase_rad" value="1.5"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="screen_S1">
        <transform name="to_world">
            <scale x="0.3" y="0.2"/>
            <rotate y="1" angle="90"/>
            <translate x="0.01" y="2.0" z="1.4"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="S1"/>
                <rgb name="radiance" value="1.5"/>
                <string name="waveform" value="display"/>
                <float name="refresh_hz" value="60"/>
                <float name="backlight_hz" value="2400"/>
                <float name="backlight_duty" value="0.5"/>
                <float name="refresh_depth" value="0.1"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="sconce_T1">
        <transform name="to_world">
            <scale x="0.1" y="0.1"/>
            <rotate y="1" angle="-90"/>
            <translate x="3.99" y="2.0" z="1.8"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8"/>
        </bsdf>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="T1"/>
                <rgb name="radiance" value="20"/>
                <string name="waveform" value="triac"/>
                <float name="mains_hz" value="50"/>
                <float name="cut_deg" value="100"/>
                <float name="phase_rad" value="0.2"/>
            </texture>
        </emitter>
    </shape>
</scene>
