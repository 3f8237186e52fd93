"""vlcsim.sensor.radiometry: radiance → photons → electrons from first principles, lens fall-off."""

from dataclasses import replace

import numpy as np
from scipy import constants

from vlcsim.camera import CHANNEL_WAVELENGTHS_M, get_preset
from vlcsim.sensor import NoiseSwitches, apply_sensor
from vlcsim.sensor.radiometry import lens_falloff, photons_per_radiance, radiance_to_photons


def test_lambertian_disc_on_axis_gives_the_electrons_of_first_principles():
    # A Lambertian disc of radiance L_c (radius a) faces the camera on its axis at distance d.
    # The lens (focal f, f-number N, transmittance T) collects, small-angle,
    #   P = T·L·(πa²)·(π(f/2N)²)/d²    (disc area × solid angle of the aperture seen from it),
    # which lands on the disc's image, of area π(a·f/d)²: E = P/area, and a pixel of area A
    # collects E·A·t·QE_c·λ_c/(h·c) electrons over the exposure t.
    cam = replace(get_preset("iphone6").cropped(95, 63), cx_px=47.0, cy_px=31.0)
    L = np.array([30.0, 40.0, 20.0])  # W·sr⁻¹·m⁻² per channel: distinct channels
    a_m, d_m, t_s = 0.05, 6.0, 1e-4
    f_m = cam.fx_px * cam.pixel_pitch_m
    power_w = cam.lens_transmittance * L * np.pi * a_m ** 2 * np.pi * (f_m / (2 * cam.f_number)) ** 2 \
        / d_m ** 2
    image_radius_m = a_m * f_m / d_m
    irradiance = power_w / (np.pi * image_radius_m ** 2)
    wavelength = np.array(CHANNEL_WAVELENGTHS_M)
    expected_e = (irradiance * cam.pixel_pitch_m ** 2 * t_s * np.array(cam.quantum_efficiency)
                  * wavelength / (constants.h * constants.c))
    # the renderer's image of the disc: radiance L_c on the pixels that see it (23 px radius)
    v, u = np.mgrid[:cam.height, :cam.width]
    inside = np.hypot(u - cam.cx_px, v - cam.cy_px) < image_radius_m / cam.pixel_pitch_m
    radiance = np.where(inside[..., None], L, 0.0).astype(np.float32)
    out = apply_sensor(radiance, camera=cam, exposure_s=t_s, noise=NoiseSwitches.off(),
                       output="raw")
    centre = out.electrons[31, 47]  # on the optical axis: v(θ)·cos⁴θ = 1
    np.testing.assert_allclose(centre, expected_e, rtol=5e-7)  # reached: 2e-8
    assert 500 < expected_e.min() and expected_e.max() < cam.full_well_e  # no clip involved
    # DN: K·e + black, K = (white − black)/full well at base ISO
    k = (cam.white_level_dn - cam.black_level_dn) / cam.full_well_e
    np.testing.assert_allclose(out.raw_dn[31, 47], k * expected_e + cam.black_level_dn, rtol=5e-7)
    assert not out.electrons[~inside].any()


def test_photons_scale_with_exposure_and_radiance_and_are_flat_without_falloff():
    cam = get_preset("iphone6").cropped(32, 24)
    one = photons_per_radiance(cam, 1e-3)
    np.testing.assert_allclose(photons_per_radiance(cam, 4e-3), 4 * one, rtol=1e-15)
    flat = np.full((24, 32, 3), 0.8, np.float32)
    p = radiance_to_photons(flat, camera=cam, exposure_s=1e-3, falloff=False)
    np.testing.assert_allclose(p, np.broadcast_to(0.8 * one, p.shape), rtol=1e-6)
    mono = radiance_to_photons(flat[..., 1], camera=cam, exposure_s=1e-3, falloff=False)
    np.testing.assert_allclose(mono, 0.8 * one[1], rtol=1e-6)  # mono = the green channel


def test_lens_falloff_is_cos4_of_the_pixel_ray_times_the_vignetting():
    cam = get_preset("generic640").scaled(64)
    f = lens_falloff(cam)
    # θ from the back-projected ray K⁻¹·(u, v, 1) of each pixel centre
    v, u = np.mgrid[:cam.height, :cam.width]
    rays = np.linalg.inv(cam.camera_matrix) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    cos_theta = (rays[2] / np.linalg.norm(rays, axis=0)).reshape(u.shape)
    vignetting = f / cos_theta ** 4
    # v = 1 on the axis, falling quadratically in tan θ to vignetting_corner at the image corner
    tan2 = 1 / cos_theta ** 2 - 1
    corner_tan2 = (cam.width / 2 / cam.fx_px) ** 2 + (cam.height / 2 / cam.fy_px) ** 2
    np.testing.assert_allclose(vignetting, 1 - (1 - cam.vignetting_corner) * tan2 / corner_tan2,
                               rtol=2e-6)
    no_vignetting = lens_falloff(replace(cam, vignetting_corner=1.0))
    np.testing.assert_allclose(no_vignetting, cos_theta ** 4, rtol=2e-6)
