<?xml version="1.0" encoding="utf-8"?>
<!-- luxapose_rig: digital twin of the Luxapose test rig (Kuo et al., MobiCom 2014; the photos in
     shared/real/luxapose). Five LEDs, 50 % duty square waves at 2000/2500/3000/3500/4000 Hz, on
     the corners and centre of a 28 x 29 inch rectangle (w = 0.7112 m along x, l = 0.7366 m along
     y) 2.46 m above the floor; world origin on the floor under the rig centre, z up. 2000 Hz at
     (+w/2, +l/2), 2500 (-w/2, +l/2), 3000 (-w/2, -l/2), 3500 (+w/2, -l/2), 4000 (0, 0).
     Each LED is a dome (vlcsim.luminaire, luminaire_shape="sphere"): the photos image every LED
     round from 10 to 66 degrees off its axis, so each is a disc of radius $led_<id>_radius_m
     turned towards the camera ($cam_x/y/z: set them to the camera position, as
     vlcsim.report.twin does), with the dome's apparent radial profile (a core of $led_edge of
     the radius, an exponential skirt of length $led_skirt_length), a cos^n beam about the
     downward axis and an on-axis intensity $led_<id>_intensity_cd; each driver's edges jitter by
     $led_jitter_s rms (own seed per LED, $led_<id>_jitter_seed; first-order edges $led_tau_s, off); neutral raw colour (the
     lumia1020 ISP's white balance gives the photos' cyan-white). The LEDs are alike: one radius
     and profile, an intensity each. Numbers fitted to both photos' bright bands (robust loss: the
     photos' chip hot spots are outliers) by experiments/fit_luxapose_leds.py through the twin's sensor exposed for
     vlcsim.report.twin.EXPOSURE_S (two row times, 42 us; docs/optics_isp.md). No room: the
     photos' background is black at that exposure. The camera pose here is a placeholder; render with
     world_from_camera. -->
<scene version="3.0.0">
    <default name="width" value="160"/>
    <default name="height" value="90"/>
    <default name="spp" value="4"/>
    <default name="fx" value="116.6"/>
    <default name="fy" value="116.6"/>
    <default name="cx" value="79.5"/>
    <default name="cy" value="44.5"/>
    <default name="max_depth" value="1"/>
    <default name="cam_x" value="0.72"/>
    <default name="cam_y" value="0.72"/>
    <default name="cam_z" value="1.77"/>
    <default name="led_2000_radius_m" value="0.04704"/>
    <default name="led_2000_intensity_cd" value="11.52"/>
    <default name="led_2500_radius_m" value="0.04704"/>
    <default name="led_2500_intensity_cd" value="18.24"/>
    <default name="led_3000_radius_m" value="0.04704"/>
    <default name="led_3000_intensity_cd" value="14.24"/>
    <default name="led_3500_radius_m" value="0.04704"/>
    <default name="led_3500_intensity_cd" value="12.33"/>
    <default name="led_4000_radius_m" value="0.04704"/>
    <default name="led_4000_intensity_cd" value="12.62"/>
    <default name="led_edge" value="0.0515"/>
    <default name="led_skirt" value="exponential"/>
    <default name="led_skirt_level" value="1"/>
    <default name="led_skirt_length" value="0.1158"/>
    <default name="led_jitter_s" value="12e-6"/>
    <default name="led_2000_jitter_seed" value="1"/>
    <default name="led_2500_jitter_seed" value="2"/>
    <default name="led_3000_jitter_seed" value="3"/>
    <default name="led_3500_jitter_seed" value="4"/>
    <default name="led_4000_jitter_seed" value="5"/>
    <default name="led_tau_s" value="0"/>
    <default name="led_slow_fraction" value="1"/>
    <default name="led_beam_n" value="1.761"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="vlc_rolling_shutter">
        <float name="fx" value="$fx"/>
        <float name="fy" value="$fy"/>
        <float name="cx" value="$cx"/>
        <float name="cy" value="$cy"/>
        <transform name="to_world">
            <lookat origin="0.72, 0.72, 1.77" target="0, 0, 2.46" up="0, 0, 1"/>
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

    <shape type="disk" id="led_2000">
        <transform name="to_world">
            <scale value="$led_2000_radius_m"/>
            <lookat origin="0.3556, 0.3683, 2.46" target="$cam_x, $cam_y, $cam_z" up="1, 0, 0"/>
        </transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="2000"/>
                <float name="intensity_cd" value="$led_2000_intensity_cd"/>
                <rgb name="colour" value="1, 1, 1"/>
                <string name="luminaire_shape" value="sphere"/>
                <string name="beam" value="cosn"/>
                <float name="beam_n" value="$led_beam_n"/>
                <float name="edge" value="$led_edge"/>
                <string name="skirt" value="$led_skirt"/>
                <float name="skirt_level" value="$led_skirt_level"/>
                <float name="skirt_length" value="$led_skirt_length"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="2000"/>
                <float name="jitter_s" value="$led_jitter_s"/>
                <float name="rise_tau_s" value="$led_tau_s"/>
                <float name="fall_tau_s" value="$led_tau_s"/>
                <float name="slow_fraction" value="$led_slow_fraction"/>
                <integer name="jitter_seed" value="$led_2000_jitter_seed"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="0.0"/>
            </texture>
        </emitter>
    </shape>

    <shape type="disk" id="led_2500">
        <transform name="to_world">
            <scale value="$led_2500_radius_m"/>
            <lookat origin="-0.3556, 0.3683, 2.46" target="$cam_x, $cam_y, $cam_z" up="1, 0, 0"/>
        </transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="2500"/>
                <float name="intensity_cd" value="$led_2500_intensity_cd"/>
                <rgb name="colour" value="1, 1, 1"/>
                <string name="luminaire_shape" value="sphere"/>
                <string name="beam" value="cosn"/>
                <float name="beam_n" value="$led_beam_n"/>
                <float name="edge" value="$led_edge"/>
                <string name="skirt" value="$led_skirt"/>
                <float name="skirt_level" value="$led_skirt_level"/>
                <float name="skirt_length" value="$led_skirt_length"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="2500"/>
                <float name="jitter_s" value="$led_jitter_s"/>
                <float name="rise_tau_s" value="$led_tau_s"/>
                <float name="fall_tau_s" value="$led_tau_s"/>
                <float name="slow_fraction" value="$led_slow_fraction"/>
                <integer name="jitter_seed" value="$led_2500_jitter_seed"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="1.3"/>
            </texture>
        </emitter>
    </shape>

    <shape type="disk" id="led_3000">
        <transform name="to_world">
            <scale value="$led_3000_radius_m"/>
            <lookat origin="-0.3556, -0.3683, 2.46" target="$cam_x, $cam_y, $cam_z" up="1, 0, 0"/>
        </transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="3000"/>
                <float name="intensity_cd" value="$led_3000_intensity_cd"/>
                <rgb name="colour" value="1, 1, 1"/>
                <string name="luminaire_shape" value="sphere"/>
                <string name="beam" value="cosn"/>
                <float name="beam_n" value="$led_beam_n"/>
                <float name="edge" value="$led_edge"/>
                <string name="skirt" value="$led_skirt"/>
                <float name="skirt_level" value="$led_skirt_level"/>
                <float name="skirt_length" value="$led_skirt_length"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="3000"/>
                <float name="jitter_s" value="$led_jitter_s"/>
                <float name="rise_tau_s" value="$led_tau_s"/>
                <float name="fall_tau_s" value="$led_tau_s"/>
                <float name="slow_fraction" value="$led_slow_fraction"/>
                <integer name="jitter_seed" value="$led_3000_jitter_seed"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="2.6"/>
            </texture>
        </emitter>
    </shape>

    <shape type="disk" id="led_3500">
        <transform name="to_world">
            <scale value="$led_3500_radius_m"/>
            <lookat origin="0.3556, -0.3683, 2.46" target="$cam_x, $cam_y, $cam_z" up="1, 0, 0"/>
        </transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="3500"/>
                <float name="intensity_cd" value="$led_3500_intensity_cd"/>
                <rgb name="colour" value="1, 1, 1"/>
                <string name="luminaire_shape" value="sphere"/>
                <string name="beam" value="cosn"/>
                <float name="beam_n" value="$led_beam_n"/>
                <float name="edge" value="$led_edge"/>
                <string name="skirt" value="$led_skirt"/>
                <float name="skirt_level" value="$led_skirt_level"/>
                <float name="skirt_length" value="$led_skirt_length"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="3500"/>
                <float name="jitter_s" value="$led_jitter_s"/>
                <float name="rise_tau_s" value="$led_tau_s"/>
                <float name="fall_tau_s" value="$led_tau_s"/>
                <float name="slow_fraction" value="$led_slow_fraction"/>
                <integer name="jitter_seed" value="$led_3500_jitter_seed"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="3.9"/>
            </texture>
        </emitter>
    </shape>

    <shape type="disk" id="led_4000">
        <transform name="to_world">
            <scale value="$led_4000_radius_m"/>
            <lookat origin="0.0000, 0.0000, 2.46" target="$cam_x, $cam_y, $cam_z" up="1, 0, 0"/>
        </transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="4000"/>
                <float name="intensity_cd" value="$led_4000_intensity_cd"/>
                <rgb name="colour" value="1, 1, 1"/>
                <string name="luminaire_shape" value="sphere"/>
                <string name="beam" value="cosn"/>
                <float name="beam_n" value="$led_beam_n"/>
                <float name="edge" value="$led_edge"/>
                <string name="skirt" value="$led_skirt"/>
                <float name="skirt_level" value="$led_skirt_level"/>
                <float name="skirt_length" value="$led_skirt_length"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="4000"/>
                <float name="jitter_s" value="$led_jitter_s"/>
                <float name="rise_tau_s" value="$led_tau_s"/>
                <float name="fall_tau_s" value="$led_tau_s"/>
                <float name="slow_fraction" value="$led_slow_fraction"/>
                <integer name="jitter_seed" value="$led_4000_jitter_seed"/>
                <float name="duty" value="0.5"/>
                <float name="phase_rad" value="5.2"/>
            </texture>
        </emitter>
    </shape>
</scene>
