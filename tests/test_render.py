"""Rolling-shutter rendering checked against closed forms (tiny images, few spp, seeded)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.io import read_exr
from vlcsim.render import render, render_basis, row_means, timing_for
from vlcsim.scene import list_leds, load_scene, parse_leds
from vlcsim.waveforms import Constant, Square

from .scene_xml import rolling_shutter_scene

CAM = get_preset("iphone6").scaled(160)  # 160×120, τ_row = 258 µs, Nyquist 1937 Hz
EXPOSURE_S = 1 / 8000


@pytest.fixture(scope="module")
def wall():
    return load_scene("wall_plain", camera=CAM, spp=8)


def row_stats(image):
    """Per-row mean over columns of the green channel and its standard error."""
    g = image[..., 1].astype(np.float64)
    return g.mean(axis=1), g.std(axis=1, ddof=1) / np.sqrt(g.shape[1])


def test_row_ratio_equals_analytic_window_mean(wall):
    """(a) modulated / constant render per row = exact window mean of the square wave."""
    mod = render(wall, spp=8, seed=1, exposure_s=EXPOSURE_S)
    const = render(wall, spp=8, seed=2, exposure_s=EXPOSURE_S, waveforms={"tag": Constant()})
    m = row_means(wall, timing_for(CAM, exposure_s=EXPOSURE_S))["tag"]
    assert 0.0 <= m.min() < 0.05 and m.max() > 0.95  # real on/off bands at this exposure
    mod_mean, mod_err = row_stats(mod.radiance)
    const_mean, const_err = row_stats(const.radiance)
    z = (mod_mean - m * const_mean) / np.hypot(mod_err, m * const_err).clip(1e-12)
    assert np.max(np.abs(z)) < 5.0
    assert np.mean(z**2) < 2.0  # z-scores are consistent with pure Monte Carlo noise


@pytest.mark.slow
def test_three_strategies_agree(wall):
    """(b) single-pass, basis and row-by-row agree within Monte Carlo error, row by row."""
    frames = {s: render(wall, spp=8, seed=10 + i, exposure_s=EXPOSURE_S, strategy=s)
              for i, s in enumerate(["single-pass", "basis", "row-by-row"])}
    ref_mean, ref_err = row_stats(frames["single-pass"].radiance)
    for name in ("basis", "row-by-row"):
        mean, err = row_stats(frames[name].radiance)
        z = (mean - ref_mean) / np.hypot(err, ref_err).clip(1e-12)
        assert np.max(np.abs(z)) < 5.0, name
        assert np.mean(z**2) < 2.0, name


@pytest.mark.slow
def test_row_by_row_agrees_with_single_pass_with_several_emitters():
    """Office (four LEDs and a window): row-by-row matches single-pass row by row (Dr.Jit's frozen
    replay of the row renderer got most rows wrong here)."""
    office = load_scene("office", camera=CAM, spp=4)
    ref_mean, ref_err = row_stats(render(office, spp=4, seed=21, exposure_s=EXPOSURE_S).radiance)
    mean, err = row_stats(render(office, spp=4, seed=22, exposure_s=EXPOSURE_S,
                                 strategy="row-by-row").radiance)
    z = (mean - ref_mean) / np.hypot(err, ref_err).clip(1e-12)
    assert np.max(np.abs(z)) < 5.0
    assert np.mean(z**2) < 2.0


def test_basis_led_images_hold_no_ambient_light():
    """Office (a window as ambient light): with the same seed the basis samples the same paths as
    single-pass, so its ambient image is the render with every LED off and its composed frame the
    single-pass frame (float32 rounding); LED images rendered with the window on counted the
    ambient light 1 + Σ M_k times (1.9× in the rows without LEDs)."""
    office = load_scene("office", camera=CAM, spp=2)
    off = {led.led_id: Constant(0.0) for led in office.leds}
    basis = render_basis(office, seed=5)
    dark = render(office, seed=5, waveforms=off).radiance
    np.testing.assert_allclose(basis.ambient, dark, rtol=1e-5, atol=1e-6)
    assert dark.mean() > 0.05
    frame = render(office, seed=5, exposure_s=EXPOSURE_S).radiance
    composed = render(office, seed=5, exposure_s=EXPOSURE_S, strategy="basis").radiance
    np.testing.assert_allclose(composed, frame, rtol=1e-4, atol=1e-5)


def test_row_profile_peak_at_digital_frequency(wall):
    """(c) the row profile's spectral peak sits at f·τ_row cycles per row."""
    f_hz = 700.0
    mod = render(wall, spp=8, seed=3, exposure_s=EXPOSURE_S, waveforms={"tag": Square(f_hz)})
    const = render(wall, spp=8, seed=3, exposure_s=EXPOSURE_S, waveforms={"tag": Constant()})
    profile = mod.radiance[..., 1].mean(1) / const.radiance[..., 1].mean(1)
    profile -= profile.mean()
    nu = np.linspace(0.01, 0.5, 20001)  # cycles per row, dense DTFT (not FFT bins)
    rows = np.arange(profile.size)
    spectrum = np.abs(np.exp(-2j * np.pi * np.outer(nu, rows)) @ profile)
    expected = f_hz * CAM.row_time_s
    assert abs(nu[np.argmax(spectrum)] - expected) < 0.25 / profile.size


def test_contrast_vanishes_for_whole_periods(wall):
    """(d) τ_exp equal to a whole number of periods leaves no bands; 1.5 periods does."""
    f_hz = 800.0

    def contrast(exposure_s):
        mod = render(wall, spp=8, seed=4, exposure_s=exposure_s, waveforms={"tag": Square(f_hz)})
        const = render(wall, spp=8, seed=4, exposure_s=exposure_s, waveforms={"tag": Constant()})
        ratio = mod.radiance[..., 1].mean(1) / const.radiance[..., 1].mean(1)
        return (ratio.max() - ratio.min()) / (ratio.max() + ratio.min())

    assert contrast(2 / f_hz) < 1e-3
    assert contrast(1.5 / f_hz) > 0.1


EDGE_SCENE = rolling_shutter_scene("""
    <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
    <shape type="rectangle" id="white">
        <transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="90"/>
            <translate x="-2" y="2" z="0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.9"/></bsdf>
    </shape>
    <shape type="rectangle" id="black">
        <transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="90"/>
            <translate x="2" y="2" z="0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.05"/></bsdf>
    </shape>
""", width=160, height=120, spp=4, fx=100, max_depth=2,
                                   target="0, 1, 0", up="0, 0, 1")


def edge_columns(image):
    """Sub-pixel column of the white→black edge in every row (half-level crossing)."""
    g = image[..., 1].astype(np.float64)
    half = 0.5 * (np.median(g[:, :20]) + np.median(g[:, -20:]))
    cols = []
    for row in g:
        i = int(np.argmax(row < half))
        cols.append(i - 1 + (row[i - 1] - half) / (row[i - 1] - row[i]))
    return np.array(cols)


@pytest.mark.slow
def test_moving_camera_shears_a_vertical_edge(tmp_path):
    """(e) a camera translating sideways during readout shears a vertical edge by
    fx·v·Δt/Z pixels between the first and last row (edge 2 m away)."""
    path = tmp_path / "edge.xml"
    path.write_text(EDGE_SCENE)
    cam = get_preset("generic640").scaled(160)
    scene = load_scene(path, camera=cam, spp=8)
    base = scene.world_from_camera
    speed_m_s, distance_m = 4.0, 2.0

    def pose(t_s):
        p = base.copy()
        p[0, 3] += speed_m_s * t_s
        return p

    static = edge_columns(render(scene, spp=8, seed=5).radiance)
    moving = edge_columns(render(scene, spp=8, seed=5, camera_pose=pose).radiance)
    rows = np.arange(cam.height)
    slope_px_per_row = np.polyfit(rows, moving - static, 1)[0]
    expected = -cam.fx_px * speed_m_s * cam.row_time_s / distance_m  # world moves left in view
    assert slope_px_per_row == pytest.approx(expected, rel=0.05)
    assert abs(np.polyfit(rows, static, 1)[0]) < 0.02
    row_by_row = edge_columns(render(scene, spp=8, seed=6, camera_pose=pose,
                                     strategy="row-by-row").radiance)
    assert np.polyfit(rows, row_by_row - static, 1)[0] == pytest.approx(expected, rel=0.05)
    with pytest.raises(ParameterError, match="static camera"):
        render(scene, spp=8, camera_pose=pose, strategy="basis")


def test_scene_leds_have_geometry_and_distinct_frequencies():
    office = load_scene("office", camera=CAM, spp=1)
    freqs = [led.waveform.frequency_hz for led in office.leds]
    assert len(office.leds) >= 4 and len(set(freqs)) == len(freqs)
    assert [led.led_id for led in list_leds("office")] == ["A", "B", "C", "D"]
    for led in office.leds:
        assert led.centre_m[2] == pytest.approx(2.99)
        np.testing.assert_allclose(led.normal, [0, 0, -1], atol=1e-6)
        assert led.area_m2 == pytest.approx(0.3**2, rel=1e-5)
    # The camera looks straight up from 1.2 m at the room centre (OpenCV z axis = up).
    np.testing.assert_allclose(office.world_from_camera[:3, 3], [2, 2, 1.2], atol=1e-6)
    np.testing.assert_allclose(office.world_from_camera[:3, 2], [0, 0, 1], atol=1e-6)
    assert [led.led_id for led in parse_leds("wall")] == ["tag"]


def test_led_centres_project_where_the_leds_are_rendered():
    office = load_scene("office", camera=CAM, spp=4)
    frame = render(office, spp=4, waveforms={k: Constant() for k in office.textures})
    image = frame.radiance[..., 1]
    cam_from_world = np.linalg.inv(office.world_from_camera)
    for led in office.leds:
        pc = cam_from_world[:3, :3] @ led.centre_m + cam_from_world[:3, 3]
        u, v = CAM.fx_px * pc[0] / pc[2] + CAM.cx_px, CAM.fy_px * pc[1] / pc[2] + CAM.cy_px
        assert image[round(v), round(u)] > 0.5 * image.max()


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "vlcsim.cli", *args], capture_output=True,
                          text=True)


@pytest.mark.slow
def test_cli_render_writes_exr_with_metadata(tmp_path):
    out = tmp_path / "wall.exr"
    r = run_cli("render", "wall_plain", "--out", str(out), "--width", "80", "--spp", "2",
                "--exposure-s", "0.000125", "--frequency-hz", "600", "--json")
    assert r.returncode == 0, r.stderr
    image, meta = read_exr(out)
    assert image.dtype == np.float32 and image.shape == (60, 80, 3)
    assert meta["leds"][0]["waveform"]["frequency_hz"] == 600.0
    assert meta["timing"]["exposure_s"] == 0.000125
    assert json.loads(r.stdout)["scene"] == "wall_plain"  # stdout is exactly one JSON document
    assert (tmp_path / "wall.preview.png").exists()
    scenes = json.loads(run_cli("scenes", "--json").stdout)
    office = next(s for s in scenes if s["name"] == "office")
    assert {d["id"]: d["frequency_hz"] for d in office["leds"]}["A"] == 600.0


@pytest.mark.parametrize("args, name", [
    (["--exposure-s", "-1"], "exposure_s"),
    (["--exposure-s", "1"], "exposure_s"),  # longer than the frame
    (["--frequency-hz", "5000"], "frequency_hz"),  # at/above the row Nyquist (968 Hz at 80 px)
    (["--spp", "0"], "spp"),
    (["--width", "0"], "width"),
    (["--row-time-s", "0"], "row_time_s"),
    (["--duty", "1.5"], "duty"),
    (["--strategy", "fast"], "--strategy"),
    (["--spp", "abc"], "--spp"),
    (["--spp", "100000000000"], "spp"),
    (["--waveform", "ook", "--bits", "10a1", "--symbol-rate-hz", "500"], "bits"),
    (["--iso", "-5", "--out-png"], "iso"),
])
@pytest.mark.slow
def test_cli_bad_input_is_one_line_exit_2_and_no_output(tmp_path, args, name):
    out = tmp_path / ("bad.png" if "--out-png" in args else "bad.exr")
    args = [a for a in args if a != "--out-png"]
    r = run_cli("render", "wall_plain", "--out", str(out), "--width", "80", *args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and name in r.stderr
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_cli_unknown_scene_and_bad_suffix(tmp_path):
    r = run_cli("render", "nosuchscene", "--out", str(tmp_path / "a.exr"))
    assert r.returncode == 2 and "scene" in r.stderr and len(r.stderr.splitlines()) == 1
    r = run_cli("render", "wall", "--out", str(tmp_path / "a.txt"))
    assert r.returncode == 2 and "--out" in r.stderr


LED_VIEW_SCENE = rolling_shutter_scene("""
    <shape type="rectangle" id="panel">
        <transform name="to_world"><scale x="5" y="5"/><rotate x="1" angle="180"/>
            <translate x="0" y="0" z="1"/></transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="panel"/> <rgb name="radiance" value="300"/>
                <string name="waveform" value="constant"/>
            </texture>
        </emitter>
    </shape>
""", width=40, height=30, spp=4, fx=40)
DECLARED_LEVEL = 300.0  # W sr^-1 m^-2 per channel, the panel's declared radiance


def write_led_view(folder):
    path = folder / "led_view.xml"
    path.write_text(LED_VIEW_SCENE)
    return path


def test_rgb_render_reads_the_declared_radiance_of_an_led_in_view(tmp_path):
    """A constant LED filling the view, direct light only: every pixel reads V = 300 per channel."""
    frame = render(write_led_view(tmp_path), camera=get_preset("iphone6").scaled(40), spp=4,
                   max_depth=1)
    np.testing.assert_allclose(frame.radiance, DECLARED_LEVEL, rtol=1e-6)


SPECTRAL_CHECK = """
import json, sys, numpy as np
from vlcsim.render import render, resolve_camera
from vlcsim.spectral import SpectralCamera
spectral = SpectralCamera()
led = render(sys.argv[1], camera=resolve_camera("iphone6", 40), spp=16, max_depth=1,
             spectral=spectral)
wall = render("wall_plain", camera=resolve_camera("iphone6", 80), spp=16, exposure_s=1 / 8000,
              spectral=spectral)
print(json.dumps({"led": led.radiance.reshape(-1, 3).mean(0).tolist(),
                  "wall": wall.radiance.reshape(-1, 3).mean(0).tolist(),
                  "expected": spectral.channel_radiance(1.0).tolist(),
                  "variant": led.metadata["variant"]}))
"""


@pytest.fixture(scope="module")
def spectral_renders(tmp_path_factory):
    """Renders in llvm_ad_spectral (a subprocess: one variant per process)."""
    scene = write_led_view(tmp_path_factory.mktemp("spectral"))
    r = subprocess.run([sys.executable, "-c", SPECTRAL_CHECK, str(scene)], capture_output=True,
                       text=True, env={**os.environ, "VLCSIM_VARIANT": "llvm_ad_spectral"})
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["variant"] == "llvm_ad_spectral"
    return {k: np.array(v) if k != "variant" else v for k, v in out.items()}


@pytest.mark.slow
def test_spectral_render_reads_the_declared_level_of_an_led_in_view(spectral_renders):
    """The same LED in a spectral variant: its raw RGB channels average to V = 300, with the
    channel ratios of ∫L(λ)·λ·s_c(λ)dλ (colour-science SPD and sensitivities)."""
    led, unit = spectral_renders["led"], spectral_renders["expected"]
    assert led.mean() == pytest.approx(DECLARED_LEVEL, rel=0.01)
    np.testing.assert_allclose(led / led.mean(), unit / unit.mean(), rtol=0.02)


def test_spectral_render_keeps_the_level_and_gives_the_camera_channel_ratios(spectral_renders):
    """Grey wall lit by a phosphor-white LED: light transport is the same at every wavelength, so
    the spectral render's channel mean equals the RGB render's grey level, and its channel ratios
    are those of the LED SPD on the camera."""
    rgb = render("wall_plain", camera=get_preset("iphone6").scaled(80), spp=16,
                 exposure_s=1 / 8000).radiance.reshape(-1, 3).mean(0)
    wall, unit = spectral_renders["wall"], spectral_renders["expected"]
    assert wall.mean() == pytest.approx(rgb.mean(), rel=0.03)
    np.testing.assert_allclose(wall / wall[1], unit / unit[1], rtol=0.02)


def test_spectral_needs_a_spectral_variant():
    from vlcsim.spectral import SpectralCamera

    with pytest.raises(ParameterError, match="spectral variant"):
        load_scene("wall_plain", camera=CAM, spp=1, spectral=SpectralCamera())


RENDER_HASH = """
import hashlib, sys
from vlcsim.render import render
for strategy in ("single-pass", "row-by-row"):
    frame = render("office", width=160, spp=1, seed=7, strategy=strategy)
    print(strategy, hashlib.sha256(frame.radiance.tobytes()).hexdigest())
"""


@pytest.mark.slow
def test_same_seed_gives_the_same_bytes_in_another_process():
    """Scene loading must not reorder emitters between processes (Mitsuba's shape merging did),
    and row-by-row must not depend on a frozen function's replay (Dr.Jit's dr.freeze did)."""
    runs = [subprocess.run([sys.executable, "-c", RENDER_HASH], capture_output=True, text=True)
            for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr
    assert runs[0].stdout.split("\n")[:2] == runs[1].stdout.split("\n")[:2]
    assert len(runs[0].stdout.split()) == 4


@pytest.mark.slow
def test_row_by_row_same_seed_same_bytes_in_one_process(wall):
    a = render(wall, spp=8, seed=9, strategy="row-by-row", exposure_s=EXPOSURE_S).radiance
    b = render(wall, spp=8, seed=9, strategy="row-by-row", exposure_s=EXPOSURE_S).radiance
    assert a.tobytes() == b.tobytes()


def band_phase_rad(frame, const, frequency_hz, row_time_s):
    """Phase φ of the row profile's fundamental, profile ≈ A·cos(2π·f·τ_row·r + φ) + c."""
    profile = frame.radiance[..., 1].mean(1) / const.radiance[..., 1].mean(1)
    arg = 2 * np.pi * frequency_hz * row_time_s * np.arange(profile.size)
    design = np.stack([np.cos(arg), np.sin(arg), np.ones_like(arg)], axis=1)
    a, b, _ = np.linalg.lstsq(design, profile, rcond=None)[0]
    return np.arctan2(-b, a)


def test_blanking_delays_the_bands_of_later_frames(wall):
    """Frame K starts at t0 + K·(rows·τ_row + blanking): adding a blanking b shifts frame 1's
    bands by 2π·f·b (here π/2 for b = 1/(4f)), and frame 1 equals frame 0 started τ_frame later."""
    f_hz, blanking_s = 800.0, 1 / (4 * 800.0)
    kw = dict(spp=8, seed=12, exposure_s=EXPOSURE_S, waveforms={"tag": Square(f_hz)})
    const = render(wall, spp=8, seed=13, exposure_s=EXPOSURE_S, waveforms={"tag": Constant()})
    no_blank = render(wall, frame_index=1, blanking_s=0.0, **kw)
    blank = render(wall, frame_index=1, blanking_s=blanking_s, **kw)
    shift = band_phase_rad(blank, const, f_hz, CAM.row_time_s) \
        - band_phase_rad(no_blank, const, f_hz, CAM.row_time_s)
    expected = 2 * np.pi * f_hz * blanking_s
    assert np.angle(np.exp(1j * (shift - expected))) == pytest.approx(0.0, abs=0.05)
    later = render(wall, t0_s=CAM.height * CAM.row_time_s + blanking_s, **kw)
    np.testing.assert_allclose(blank.radiance, later.radiance, rtol=1e-6, atol=1e-7)
    assert blank.metadata["frame_index"] == 1
    np.testing.assert_allclose(blank.row_windows_s, later.row_windows_s, rtol=1e-12)


@pytest.mark.parametrize("kwargs, name", [
    ({"width": 80}, "width"), ({"camera": "generic640"}, "camera"), ({"max_depth": 2}, "max_depth"),
    ({"spp": 4}, "spp"), ({"spectral": "any"}, "spectral"),
])
def test_loaded_scene_refuses_settings_it_was_not_loaded_with(wall, kwargs, name):
    if name == "spectral":
        from vlcsim.spectral import SpectralCamera

        kwargs = {"spectral": SpectralCamera()}
    with pytest.raises(ParameterError) as err:
        render(wall, **kwargs)
    assert err.value.name == name
    assert render(wall, camera="iphone6", width=160, spp=8, max_depth=4).radiance.shape == \
        (120, 160, 3)


def test_far_frame_start_is_refused_with_the_allowed_range(wall):
    bound = 2**28 * CAM.row_time_s
    assert render(wall, spp=8, t0_s=0.99 * bound, exposure_s=EXPOSURE_S).metadata["frame_start_s"] \
        == pytest.approx(0.99 * bound)
    with pytest.raises(ParameterError, match="2\\^28"):
        render(wall, spp=8, t0_s=1e300)
    with pytest.raises(ParameterError, match="t0_s"):
        render(wall, spp=8, t0_s=0.9 * bound, frame_index=int(0.2 * bound / CAM.frame_period_s))


def test_strategies_are_a_mapping_of_functions():
    from vlcsim.render import STRATEGIES

    assert set(STRATEGIES) == {"single-pass", "basis", "row-by-row"}
    assert all(callable(f) for f in STRATEGIES.values())


@pytest.mark.slow
def test_cli_png_is_the_sensor_model_applied_to_the_exr(tmp_path):
    from vlcsim.io import read_image
    from vlcsim.render import resolve_camera
    from vlcsim.sensor import apply_sensor

    common = ["wall_plain", "--width", "80", "--spp", "2", "--seed", "4",
              "--exposure-s", "0.0005"]
    assert run_cli("render", *common, "--out", str(tmp_path / "f.exr")).returncode == 0
    r = run_cli("render", *common, "--out", str(tmp_path / "f.png"), "--iso", "400",
                "--bit-depth", "16", "--encoding", "srgb")
    assert r.returncode == 0, r.stderr
    radiance, meta = read_exr(tmp_path / "f.exr")
    expected = apply_sensor(radiance, camera=resolve_camera("iphone6", 80), exposure_s=5e-4,
                            iso=400, seed=4, output="srgb", bit_depth_out=16).image
    png = read_image(tmp_path / "f.png")
    assert png.dtype == np.uint16
    np.testing.assert_array_equal(png, expected)


def test_one_pass_motion_blur_spreads_an_edge_over_the_exposure_travel(tmp_path):
    """Camera translating sideways at v during a long exposure τ: with ``pose_samples`` the edge
    2 m away is blurred in one pass into a ramp of length L = fx·v·τ/Z (10–90% width 0.8·L)
    centred where the static render puts it at mid-exposure; a scene loaded with a closed shutter
    refuses pose samples."""
    path = tmp_path / "edge.xml"
    path.write_text(EDGE_SCENE)
    cam = get_preset("generic640").scaled(160)
    speed_m_s, exposure_s, distance_m = 20.0, 1e-2, 2.0
    travel_px = cam.fx_px * speed_m_s * exposure_s / distance_m          # 13.9 px

    def ramp(profile):
        lo, hi = np.median(profile[:15]), np.median(profile[-15:])
        f = (profile - hi) / (lo - hi)

        def cross(level):
            i = int(np.argmax(f < level))
            return i - 1 + (f[i - 1] - level) / (f[i - 1] - f[i])
        return cross(0.1) - cross(0.9), 0.5 * (cross(0.1) + cross(0.9))

    out = {}
    for samples in (1, 16):
        scene = load_scene(path, camera=cam, spp=16, motion_blur=samples > 1)
        base = scene.world_from_camera

        def pose(t, base=base):
            m = base.copy()
            m[:3, 3] += (speed_m_s * t, 0.0, 0.0)
            return m
        frame = render(scene, camera_pose=pose, exposure_s=exposure_s, row_time_s=1e-8,
                       blanking_s=0.02, pose_samples=samples, seed=2)
        out[samples] = ramp(frame.radiance[..., 1].astype(np.float64).mean(0))
        if samples == 1:
            with pytest.raises(ParameterError, match="pose_samples"):
                render(scene, camera_pose=pose, exposure_s=exposure_s, row_time_s=1e-8,
                       blanking_s=0.02, pose_samples=4)
    (w_static, c_static), (w_blur, c_blur) = out[1], out[16]
    assert w_static < 1.5
    assert w_blur == pytest.approx(0.8 * travel_px, rel=0.05)
    assert abs(c_blur - c_static) < 0.2
