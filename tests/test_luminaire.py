"""Luminaires against closed forms: beam intensity at θ, cd → radiance, flux, glow-skirt extent,
the luminous-efficacy conversion, photometric files, and RGB = spectral luminance."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.luminaire import (
    MIN_COS,
    Beam,
    Luminaire,
    Profile,
    beam_factor,
    luminance_per_channel_radiance,
    profile_value,
    read_beam_file,
)
from vlcsim.render import render
from vlcsim.scene import load_scene, parse_leds
from vlcsim.spectral import DEFAULT_CAMERA, DEFAULT_LED

from .scene_xml import rolling_shutter_scene

CAM = get_preset("generic640").scaled(64)  # 64×48, fx = 55.4 px
RADIUS_M = 0.05
DISTANCE_M = 1.0

LED_SHAPE = """
    <shape type="{shape}" id="led_A">
        <transform name="to_world"><scale value="{scale}"/></transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="A"/>
                {level}
                <string name="waveform" value="constant"/>
                {luminaire}
            </texture>
        </emitter>
    </shape>
"""


def write_scene(folder, *, theta_deg=0.0, distance_m=DISTANCE_M, shape="disk", scale=RADIUS_M,
                level='<float name="intensity_cd" value="20"/>', luminaire="", name="led.xml"):
    t = math.radians(theta_deg)
    origin = f"{distance_m * math.sin(t):.9g}, 0, {distance_m * math.cos(t):.9g}"
    path = folder / name
    shapes = LED_SHAPE.format(shape=shape, scale=scale, level=level, luminaire=luminaire)
    path.write_text(rolling_shutter_scene(shapes, width=64, height=48, spp=16, fx=55,
                                          origin=origin, target="0, 0, 0", float32=False))
    return path


def rendered_intensity_cd(path, spp=16) -> float:
    """Luminous intensity towards the camera from a render: Σ L·Ω_pixel·d² times κ.

    A pixel at (u, v) subtends ``Ω = cos³α/f²`` (α its angle off the optical axis); the LED is
    small and far (d = 1 m), so every point of it is at distance d within 0.1 %.
    """
    frame = render(path, camera=CAM, spp=spp, max_depth=1, exposure_s=1e-3)
    mean = frame.radiance.mean(axis=2).astype(np.float64)
    v, u = np.mgrid[0:CAM.height, 0:CAM.width]
    f = CAM.fx_px
    cos_a = 1 / np.sqrt(1 + ((u - CAM.cx_px) ** 2 + (v - CAM.cy_px) ** 2) / f**2)
    flux = float((mean * cos_a**3 / f**2).sum()) * DISTANCE_M**2
    return flux * luminance_per_channel_radiance(DEFAULT_LED, DEFAULT_CAMERA)


# --- closed forms, numpy ---------------------------------------------------------------------

def test_beam_flux_factors_are_the_hemisphere_integrals():
    t = np.radians(np.linspace(0, 90, 20001))
    for beam, closed in ((Beam(), math.pi), (Beam("cosn", n=3), 2 * math.pi / 4),
                         (Beam("dome"), 1.5 * math.pi)):
        numeric = 2 * math.pi * np.trapezoid(beam.intensity(t) * np.sin(t), t)
        assert beam.flux_factor() == pytest.approx(closed, rel=1e-12)
        assert numeric == pytest.approx(closed, rel=1e-6)
    table = Beam("table", angles_deg=(0, 45, 90), relative=(2.0, 1.0, 0.0))  # normalized at 0
    assert table.intensity(np.radians(45.0)) == pytest.approx(0.5)


def test_radiance_factor_times_cos_is_the_relative_intensity():
    """The texture's b(cos θ) table, interpolated, gives I(θ)/I(0) = cos^n θ."""
    beam = Beam("cosn", n=2.5)
    c = np.linspace(0.05, 1.0, 97)
    b = beam_factor(c, beam.factor_table())
    np.testing.assert_allclose(b * c, c**2.5, rtol=2e-3, atol=1e-4)
    assert beam_factor(np.array([0.0]), beam.factor_table())[0] == pytest.approx(MIN_COS**1.5)


def test_cd_to_radiance_and_flux_of_a_lambertian_disc():
    """L_v = I/A; Φ = π·L·A for a flat Lambertian emitter; L₀ = L_v/κ."""
    area = math.pi * RADIUS_M**2
    lum = Luminaire(shape="disk", intensity_cd=20.0)
    assert lum.luminance_cd_m2(area) == pytest.approx(20.0 / area, rel=1e-6)
    by_flux = Luminaire(shape="disk", flux_lm=math.pi * 20.0)
    assert by_flux.luminance_cd_m2(area) == pytest.approx(20.0 / area, rel=1e-6)
    kappa = luminance_per_channel_radiance(DEFAULT_LED, DEFAULT_CAMERA)
    assert lum.core_radiance(area, DEFAULT_CAMERA) == pytest.approx(20.0 / area / kappa, rel=1e-6)
    cosn = Luminaire(shape="disk", flux_lm=100.0, beam=Beam("cosn", n=4))
    assert cosn.luminance_cd_m2(area) == pytest.approx(100.0 / (2 * math.pi / 5) / area, rel=1e-6)


def test_luminous_efficacy_ratio_from_first_principles():
    """κ = 683·∫S·V dλ / mean channel, with V(λ) and the SPD summed on a 1 nm grid here.

    683 lm/W is written here, not taken from the module: the SI value (the candela's definition,
    K_cd = 683 lm/W at 540 THz), so a wrong constant in :mod:`vlcsim.luminaire` fails."""
    import colour

    from vlcsim.spectral import SpectralCamera

    cam = SpectralCamera()
    wl = np.arange(380.0, 781.0)
    spd = np.interp(wl, cam.spd().wavelengths, cam.spd().values)
    vl = colour.colorimetry.SDS_LEFS_PHOTOPIC["CIE 1924 Photopic Standard Observer"]
    v = np.interp(wl, vl.wavelengths, vl.values)
    expected = 683.0 * np.trapezoid(spd * v, wl) / cam.unit_response().mean()
    assert luminance_per_channel_radiance(DEFAULT_LED, DEFAULT_CAMERA) == pytest.approx(expected,
                                                                                        rel=5e-3)


def test_glow_skirt_extent_ratio_is_the_closed_form():
    """The profile falls to q at r = edge + ℓ·ln(s/q) (exponential), edge + ℓ·√(2 ln(s/q))."""
    for skirt in ("exponential", "gaussian"):
        p = Profile(edge=0.5, skirt=skirt, skirt_level=0.4, skirt_length=0.07)
        r = np.linspace(0, 1, 200001)
        values = profile_value(r, np.zeros_like(r), p, disk=True)
        numeric = r[np.flatnonzero(values >= 0.1)[-1]]
        assert numeric == pytest.approx(p.extent(0.1), abs=1e-5)
        expect = 0.5 + 0.07 * (math.log(4) if skirt == "exponential" else math.sqrt(2 * math.log(4)))
        assert p.extent(0.1) / p.extent(0.5) == pytest.approx(expect / 0.5, rel=1e-12)


def test_profile_mean_of_a_disc_with_an_exponential_skirt():
    """∫p dA/A = e² + 2s·[ℓ(e + ℓ) − e^(−(1−e)/ℓ)·ℓ(1 + ℓ)] on the unit disc."""
    e, s, ell = 0.6, 0.3, 0.08
    p = Profile(edge=e, skirt_level=s, skirt_length=ell)
    tail = ell * (e + ell) - math.exp(-(1 - e) / ell) * ell * (1 + ell)
    assert p.mean("disk") == pytest.approx(e**2 + 2 * s * tail, rel=1e-6)


def test_bad_luminaires_are_one_line_errors():
    with pytest.raises(ParameterError, match="beam"):
        Beam("spot")
    with pytest.raises(ParameterError, match="either"):
        Luminaire(intensity_cd=1.0, flux_lm=1.0)
    with pytest.raises(ParameterError, match="hot_spots"):
        Profile(hot_spots=((0, 0, -1, 1),))


def test_ies_file_read_by_photompy_gives_the_table(tmp_path):
    """An IES LM-63 file of I = 100·cos²θ (photompy writes it): the beam is cos²θ."""
    photompy = pytest.importorskip("photompy")
    thetas = np.arange(0.0, 91.0, 5.0)
    values = 100 * np.cos(np.radians(thetas))[None, :] ** 2 * np.ones((1, 1))
    ies = photompy.create_ies(thetas, np.array([0.0]), values, manufacturer="vlcsim",
                              lumcat="test", test="cos2", testlab="none", issuedate="2026-01-01")
    ies.write(tmp_path / "cos2.ies")
    beam = read_beam_file(tmp_path / "cos2.ies")
    t = np.radians([0, 20, 45, 70])
    np.testing.assert_allclose(beam.intensity(t), np.cos(t) ** 2, atol=2e-3)
    path = write_scene(tmp_path, luminaire='<string name="beam_file" value="cos2.ies"/>')
    (led,) = parse_leds(path)
    assert led.luminaire.beam.kind == "table"
    np.testing.assert_allclose(led.luminaire.beam.intensity(t), np.cos(t) ** 2, atol=2e-3)


# --- through Mitsuba ------------------------------------------------------------------------

def test_rendered_intensity_of_a_lambertian_disc_is_the_declared_cd(tmp_path):
    """20 cd on axis and 20·cos 60° at 60°: the Lambertian conversion L = I/(A·cos θ)."""
    assert rendered_intensity_cd(write_scene(tmp_path)) == pytest.approx(20.0, rel=0.01)
    at60 = rendered_intensity_cd(write_scene(tmp_path, theta_deg=60, name="b.xml"))
    assert at60 == pytest.approx(10.0, rel=0.02)


SKIRT = ('<float name="edge" value="0.6"/> <float name="skirt_level" value="0.3"/>'
         '<float name="skirt_length" value="0.1"/> <string name="hot_spots" value="0.2,0,0.1,0.5"/>')
COS3 = '<string name="beam" value="cosn"/> <float name="beam_n" value="3"/>'


def test_declared_intensity_includes_the_glow_skirt(tmp_path):
    """I₀ = L_v·A_eff with A_eff = ∫p dA: the skirt and hot spot are part of the declared cd."""
    i0 = rendered_intensity_cd(write_scene(tmp_path, luminaire=SKIRT + COS3), spp=64)
    assert i0 == pytest.approx(20.0, rel=0.02)


@pytest.mark.parametrize("theta_deg", [35.0, 65.0])
def test_rendered_cosn_beam_follows_cos_n(tmp_path, theta_deg):
    """A cos³ beam against a Lambertian one of the same profile (glow skirt, hot spot), same
    seed and pose: I_cos³(θ)/I_Lambertian(θ) = cos²θ (the pixel-coverage noise cancels)."""
    cos3 = rendered_intensity_cd(write_scene(tmp_path, theta_deg=theta_deg, luminaire=SKIRT + COS3))
    lamb = rendered_intensity_cd(write_scene(tmp_path, theta_deg=theta_deg, luminaire=SKIRT,
                                             name="b.xml"))
    assert cos3 / lamb == pytest.approx(math.cos(math.radians(theta_deg)) ** 2, rel=0.01)


def test_rendered_skirt_reaches_the_declared_extent(tmp_path):
    """Seen face-on, the radial radiance profile of the render is the declared p(r)."""
    lum = ('<float name="edge" value="0.5"/> <float name="skirt_level" value="0.4"/>'
           '<float name="skirt_length" value="0.1"/>')
    path = write_scene(tmp_path, luminaire=lum, scale=0.5, distance_m=1.0)
    frame = render(path, camera=CAM, spp=16, max_depth=1, exposure_s=1e-3)
    row = frame.radiance.mean(axis=2)[24].astype(np.float64)  # pixel centre 0.5 px below axis
    core = row[30:34].mean()
    f = CAM.fx_px
    x = (np.arange(CAM.width) - CAM.cx_px) / f / 0.5  # shape-local coordinates of each pixel
    r = np.hypot(x, (24 - CAM.cy_px) / f / 0.5)
    p = Profile(edge=0.5, skirt_level=0.4, skirt_length=0.1)
    outer = (r > 0.56) & (r < 0.95)
    np.testing.assert_allclose(row[outer] / core, profile_value(r[outer], 0 * r[outer], p, disk=True),
                               rtol=0.08)


def test_dome_factor_table_is_the_relative_intensity():
    """A dome's projected area is the same from every side, so b(cos θ) = I(θ)/I(0) itself."""
    beam = Beam("cosn", n=2.5)
    c = np.linspace(0.0, 1.0, 97)
    np.testing.assert_allclose(beam_factor(c, beam.factor_table(flat=False)), c**2.5, atol=2e-3)
    with pytest.raises(ParameterError, match="hot_spots"):
        Luminaire(shape="sphere", profile=Profile(hot_spots=((0.2, 0.0, 0.1, 1.0),)))
    with pytest.raises(ParameterError, match="beam_axis"):
        Luminaire(shape="sphere", beam_axis=(0.0, 0.0, 0.0))


DOME = ('<string name="luminaire_shape" value="sphere"/> <string name="beam_axis" value="0, 0, 1"/>'
        '<string name="beam" value="cosn"/> <float name="beam_n" value="2"/>')


@pytest.mark.parametrize("theta_deg", [0.0, 60.0])
def test_rendered_dome_faces_the_camera_and_gives_cos_n_about_its_axis(tmp_path, theta_deg):
    """A dome (a disc turned towards the camera, its silhouette) with a cos² beam about +z: seen
    at θ its image is the full disc and its intensity is 20·cos²θ cd (a flat cos² disc gives the
    same intensity from an ellipse: the image shape differs, the photometry does not)."""
    path = write_scene(tmp_path, theta_deg=theta_deg, luminaire=DOME)
    t = math.radians(theta_deg)
    target = f"{math.sin(t):.9g}, 0, {math.cos(t):.9g}"
    text = path.read_text().replace(
        f'<scale value="{RADIUS_M}"/>',
        f'<scale value="{RADIUS_M}"/><lookat origin="0, 0, 0" target="{target}" up="0, 1, 0"/>')
    path.write_text(text)
    assert rendered_intensity_cd(path) == pytest.approx(20.0 * math.cos(t) ** 2, rel=0.02)
    frame = render(path, camera=CAM, spp=16, max_depth=1, exposure_s=1e-3)
    lit = (frame.radiance.mean(axis=2) > 0).astype(np.float64)
    v, u = np.mgrid[0:CAM.height, 0:CAM.width]
    var = [np.average((c - np.average(c, weights=lit)) ** 2, weights=lit) for c in (u, v)]
    assert var[0] / var[1] == pytest.approx(1.0, abs=0.15)  # round; a flat disc: cos²θ = 0.25


def test_loaded_led_reports_its_core_radiance(tmp_path):
    scene = load_scene(write_scene(tmp_path), camera=CAM, spp=1)
    (led,) = scene.leds
    kappa = luminance_per_channel_radiance(DEFAULT_LED, DEFAULT_CAMERA)
    assert led.core_radiance == pytest.approx(20.0 / (math.pi * RADIUS_M**2) / kappa, rel=1e-3)


SPECTRAL = """
import json, sys
from vlcsim.render import render, resolve_camera
from vlcsim.spectral import SpectralCamera
frame = render(sys.argv[1], camera=resolve_camera("generic640", 16), spp=16, max_depth=1,
               exposure_s=1e-3, spectral=SpectralCamera())
print(json.dumps({"mean": float(frame.radiance.mean()), "variant": frame.metadata["variant"]}))
"""


@pytest.mark.slow
def test_rgb_and_spectral_render_the_same_luminance(tmp_path):
    """An LED of 20 cd filling the view: the RGB render's channel mean is L₀ = L_v/κ, and the
    spectral render (llvm_ad_spectral, its own process) reads the same within 1 %."""
    path = write_scene(tmp_path, scale=5.0, distance_m=0.5)
    rgb = render(path, camera=get_preset("generic640").scaled(16), spp=4, max_depth=1,
                 exposure_s=1e-3).radiance
    kappa = luminance_per_channel_radiance(DEFAULT_LED, DEFAULT_CAMERA)
    expected = 20.0 / (math.pi * 25.0) / kappa
    assert rgb.mean() == pytest.approx(expected, rel=1e-5)
    r = subprocess.run([sys.executable, "-c", SPECTRAL, str(path)], capture_output=True, text=True,
                       env={**os.environ, "VLCSIM_VARIANT": "llvm_ad_spectral"})
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["variant"] == "llvm_ad_spectral"
    assert out["mean"] == pytest.approx(expected, rel=0.01)
