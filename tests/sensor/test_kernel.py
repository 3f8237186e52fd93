"""The fused Dr.Jit sensor (engine="drjit") against the numpy reference and closed forms."""

import numpy as np
import pytest
from scipy import stats

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.sensor import NoiseSwitches, apply_sensor, expose_photons
from vlcsim.sensor.photon_transfer import evaluate

CAM = get_preset("iphone6").cropped(96, 64)
SHOT_ONLY = NoiseSwitches.only("shot")


def _expose(photons, cam=CAM, **kw):
    kw = {"exposure_s": 1e-3, "engine": "drjit", "camera": cam, **kw}
    return expose_photons(np.asarray(photons, np.float32), **kw)


def _chi2_pvalue(x, pmf):
    """χ² goodness of fit of integer draws ``x`` to ``pmf(k)``, cells expecting ≥ 20 draws."""
    counts = np.bincount(x.astype(int))
    k = np.arange(counts.size)
    expected = pmf(k) * x.size
    keep = expected >= 20
    obs = np.append(counts[keep], x.size - counts[keep].sum())
    exp = np.append(expected[keep], x.size - expected[keep].sum())
    obs, exp = (obs[:-1], exp[:-1]) if exp[-1] < 20 else (obs, exp)
    return stats.chi2.sf(np.sum((obs - exp) ** 2 / exp), max(obs.size - 1, 1))


def test_noiseless_response_equals_the_numpy_sensor():
    # the deterministic chain (QE, fall-off, gain, black, clip) is the same closed form
    rad = np.random.default_rng(0).random((CAM.height, CAM.width, 3), np.float32) * 3
    kw = dict(camera=CAM, exposure_s=1e-3, iso=200, noise=NoiseSwitches.off())
    ref, dev = (apply_sensor(rad, engine=e, **kw) for e in ("numpy", "drjit"))
    assert dev.raw_dn.dtype == ref.raw_dn.dtype == np.float32
    np.testing.assert_allclose(dev.electrons, ref.electrons, rtol=2e-6)
    np.testing.assert_allclose(dev.raw_dn, ref.raw_dn, rtol=2e-6)
    quantized = NoiseSwitches.only("quantization")
    ref, dev = (apply_sensor(rad, engine=e, **{**kw, "noise": quantized}) for e in ("numpy", "drjit"))
    assert np.mean(ref.image != dev.image) < 1e-3  # ties at x.5 DN may round apart


@pytest.mark.parametrize("lam", [0.3, 3.7, 12.3, 24.9])
def test_shot_noise_is_poisson_below_the_gaussian_split(lam):
    flat = np.full((512, 512), lam / CAM.quantum_efficiency[1], np.float32)
    cam = get_preset("iphone6").cropped(512, 512)
    x = _expose(flat, cam, noise=SHOT_ONLY).electrons.reshape(-1)
    np.testing.assert_array_equal(x, np.round(x))
    lam32 = float(np.float32(flat[0, 0]) * np.float32(cam.quantum_efficiency[1]))
    assert _chi2_pvalue(x, lambda k: stats.poisson.pmf(k, lam32)) > 1e-3
    assert abs(x.mean() - lam32) < 5 * np.sqrt(lam32 / x.size)


def test_shot_noise_is_gaussian_above_the_split_and_read_noise_is_normal():
    cam = get_preset("iphone6").cropped(512, 512)
    lam = 400.0
    x = _expose(np.full((512, 512), lam / cam.quantum_efficiency[1]), cam,
                noise=SHOT_ONLY).electrons.reshape(-1).astype(np.float64)
    assert stats.kstest((x - lam) / np.sqrt(lam), "norm").pvalue > 1e-3
    r = _expose(np.zeros((512, 512)), cam, noise=NoiseSwitches.only("read")).electrons
    assert stats.kstest(r.reshape(-1) / cam.read_noise_e, "norm").pvalue > 1e-3
    # neighbouring elements draw independent normals (counter-based streams)
    assert abs(np.corrcoef(r[:, :-1].ravel(), r[:, 1:].ravel())[0, 1]) < 5 / np.sqrt(r.size)


def test_fixed_patterns_have_the_configured_spread_and_are_fixed():
    cam = get_preset("iphone6").cropped(256, 256)
    flat = np.full((256, 256), 1000.0, np.float32)
    prnu = _expose(flat, cam, noise=NoiseSwitches.only("prnu")).electrons
    assert abs(np.std(prnu / (1000 * cam.quantum_efficiency[1]) - 1) / cam.prnu - 1) < 0.03
    col = _expose(flat * 0, cam, noise=NoiseSwitches.only("column")).electrons
    assert np.ptp(col, axis=0).max() == 0  # one offset per column
    assert abs(np.std(col[0]) / cam.column_fpn_e - 1) < 4 / np.sqrt(2 * 256)
    again = _expose(flat * 0, cam, noise=NoiseSwitches.only("column"), seed=9).electrons
    np.testing.assert_array_equal(col, again)  # fixed: the frame seed does not move it
    row = _expose(flat * 0, cam, noise=NoiseSwitches.only("row")).electrons
    assert np.ptp(row, axis=1).max() == 0  # one offset per row, new every frame
    other = _expose(flat * 0, cam, noise=NoiseSwitches.only("row"), seed=9).electrons
    assert not np.array_equal(row, other)


def test_same_seed_same_bytes_other_seed_differs():
    rad = np.random.default_rng(0).random((CAM.height, CAM.width, 3), np.float32) * 0.5
    rad[:10] *= 1e-3  # dark rows: the Poisson branch
    a, b, c = (apply_sensor(rad, camera=CAM, exposure_s=1e-3, iso=800, seed=s, engine="drjit")
               for s in (5, 5, 6))
    assert a.image.tobytes() == b.image.tobytes() and a.raw_dn.tobytes() == b.raw_dn.tobytes()
    assert np.mean(a.image != c.image) > 0.5


@pytest.mark.parametrize("bayer", [False, True])
def test_a_window_drawn_alone_equals_that_window_of_the_full_frame(bayer):
    rng = np.random.default_rng(1)
    rad = rng.random((CAM.height, CAM.width, 3), np.float32) * 0.4
    rad[20:30] *= 1e-3
    kw = dict(camera=CAM, exposure_s=1e-3, iso=400, seed=3, engine="drjit", output="raw",
              bayer=bayer)
    full = apply_sensor(rad, **kw)
    r0, c0 = 17, 33  # odd origin: the Bayer phase comes from the full sensor's coordinates
    part = apply_sensor(rad[r0:r0 + 21, c0:c0 + 40], origin_px=(r0, c0), **kw)
    np.testing.assert_array_equal(part.raw_dn, full.raw_dn[r0:r0 + 21, c0:c0 + 40])
    np.testing.assert_array_equal(part.electrons, full.electrons[r0:r0 + 21, c0:c0 + 40])


@pytest.mark.slow
def test_photon_transfer_recovers_the_configured_sensor():
    res = evaluate(camera_name="iphone6", size=64, steps=30, engine="drjit")
    for q in ("gain_dn_per_e", "read_noise_e", "dark_signal_e", "saturation_capacity_e"):
        r = res[q]
        assert abs(r["recovered"] - r["configured"]) <= 0.03 * r["configured"], (q, r)


def test_bayer_output_demosaics_the_device_mosaic():
    rad = np.full((CAM.height, CAM.width, 3), 0.2, np.float32) * np.array([1, 0.5, 0.25],
                                                                          np.float32)
    out = apply_sensor(rad, camera=CAM, exposure_s=1e-3, seed=1, engine="drjit", bayer=True,
                       noise=NoiseSwitches.only("quantization"))
    ref = apply_sensor(rad, camera=CAM, exposure_s=1e-3, seed=1, engine="numpy", bayer=True,
                       noise=NoiseSwitches.only("quantization"))
    np.testing.assert_array_equal(out.raw_dn, ref.raw_dn)
    np.testing.assert_array_equal(out.image, ref.image)


def test_what_the_kernel_cannot_do_is_refused_in_one_line():
    with pytest.raises(ParameterError, match="noise.blooming") as err:
        _expose(np.ones((CAM.height, CAM.width)), noise=NoiseSwitches(blooming=True))
    assert "\n" not in str(err.value)
    with pytest.raises(ParameterError, match="origin_px"):
        _expose(np.ones((8, 8)), engine="numpy", origin_px=(0, 0))
    with pytest.raises(ParameterError, match="origin_px"):
        _expose(np.ones((8, 8)), origin_px=(60, 0))  # 8 rows from row 60 leave the sensor
    with pytest.raises(ParameterError, match="engine"):
        _expose(np.ones((CAM.height, CAM.width)), engine="torch")


@pytest.mark.parametrize("bayer", [False, True])
def test_a_basis_composed_in_the_kernel_equals_the_host_composition(bayer):
    from vlcsim.render import Basis, Composition

    rng = np.random.default_rng(4)
    shape = (CAM.height, CAM.width, 3)
    basis = Basis(leds={k: rng.random(shape, np.float32) for k in ("a", "b", "c")},
                  ambient=rng.random(shape, np.float32) * 0.1, metadata={})
    means = {k: rng.random(CAM.height) for k in basis.leds}
    comp = Composition(basis, means, ambient_scale=0.5)
    host = comp.radiance()
    np.testing.assert_allclose(host, basis.ambient * 0.5 + sum(
        means[k][:, None, None].astype(np.float32) * basis.leds[k] for k in basis.leds),
        rtol=1e-5)
    kw = dict(camera=CAM, exposure_s=1e-3, iso=400, seed=2, engine="drjit", bayer=bayer)
    off = dict(kw, noise=NoiseSwitches.off()) if not bayer else dict(
        kw, noise=NoiseSwitches.only("quantization"))
    a, b = apply_sensor(comp, **off), apply_sensor(host, **off)
    np.testing.assert_allclose(a.electrons, b.electrons, rtol=1e-5)
    noisy = apply_sensor(comp, **kw), apply_sensor(host, **kw)  # same draws, same λ to 1 ulp
    assert np.mean(noisy[0].raw_dn != noisy[1].raw_dn) < 1e-3
    assert np.array_equal(apply_sensor(comp, **kw).raw_dn, noisy[0].raw_dn)
    with pytest.raises(ParameterError, match="means"):
        apply_sensor(Composition(basis, {"a": means["a"]}), **kw)
