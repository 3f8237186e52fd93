"""vlcsim.sensor (apply_sensor, expose_photons): the exposure rule, seeds, errors, metadata."""

from dataclasses import replace

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.render import Frame
from vlcsim.sensor import NoiseSwitches, apply_sensor, expose_photons, photons_per_radiance

CAM = get_preset("iphone6").cropped(96, 64)


def _flat(value, cam=CAM, channels=3):
    shape = (cam.height, cam.width) + ((channels,) if channels == 3 else ())
    return np.full(shape, value, np.float32)


def _frame(radiance, exposure_s, cam=CAM):
    timing = cam.rolling_shutter(exposure_s=exposure_s)
    return Frame(radiance=radiance, row_windows_s=timing.row_windows(),
                 metadata={"timing": timing.to_dict()})


def test_a_frame_is_exposed_with_its_own_exposure():
    t = 1 / 8000  # the preset's exposure is 1/1000 s: 8× longer
    assert CAM.exposure_s == 8 * t
    frame = _frame(_flat(2.0), t)
    kw = dict(camera=CAM, noise=NoiseSwitches.off(), falloff=False)
    out = apply_sensor(frame, **kw)
    expected_e = 2.0 * photons_per_radiance(CAM, t) * np.array(CAM.quantum_efficiency)
    np.testing.assert_allclose(out.electrons[0, 0], expected_e, rtol=2e-6)
    assert out.exposure_s == t and out.metadata["exposure_s"] == t
    same = apply_sensor(frame, exposure_s=t, **kw)  # its own exposure, said again, is fine
    np.testing.assert_array_equal(same.raw_dn, out.raw_dn)
    with pytest.raises(ParameterError, match="exposure_s") as err:
        apply_sensor(frame, exposure_s=CAM.exposure_s, **kw)
    assert "\n" not in str(err.value)


def test_a_bare_array_needs_its_exposure():
    for call in (lambda: apply_sensor(_flat(2.0), camera=CAM),
                 lambda: expose_photons(_flat(100.0), camera=CAM)):
        with pytest.raises(ParameterError, match="exposure_s") as err:
            call()
        assert "\n" not in str(err.value)
    broken = Frame(radiance=_flat(2.0), row_windows_s=np.zeros((CAM.height, 2)), metadata={})
    with pytest.raises(ParameterError, match="radiance"):
        apply_sensor(broken, camera=CAM)


def test_same_seed_same_bytes_and_different_seed_differs():
    rad = np.random.default_rng(0).random((CAM.height, CAM.width, 3), np.float32) * 0.5
    rad[:10] *= 1e-3  # dark rows exercise the exact Poisson branch
    a, b, c = (apply_sensor(rad, camera=CAM, exposure_s=1e-3, iso=800, seed=s)
               for s in (5, 5, 6))
    assert np.mean(a.raw_dn == CAM.white_level_dn) < 0.3  # mostly unsaturated
    assert a.image.tobytes() == b.image.tobytes()
    assert a.raw_dn.tobytes() == b.raw_dn.tobytes()
    assert np.mean(a.image != c.image) > 0.5  # other noise nearly everywhere


@pytest.mark.parametrize("kwargs", [
    {"iso": -100}, {"iso": 0}, {"iso": 1e300}, {"iso": 16}, {"iso": 3000}, {"iso": float("nan")},
    {"exposure_s": 0}, {"exposure_s": -1e-3}, {"bit_depth_out": 12}, {"output": "jpeg"},
    {"seed": -1}, {"seed": 1.5}, {"gamma": 0},
    {"noise": NoiseSwitches(quantization=False), "bayer": True},
])
def test_bad_sensor_parameters_one_line_errors(kwargs):
    kwargs = {"exposure_s": 1e-3, **kwargs}
    with pytest.raises(ParameterError) as err:
        apply_sensor(_flat(0.1), camera=CAM, **kwargs)
    assert "\n" not in str(err.value)


def test_iso_range_is_the_presets():
    # iPhone 6: ISO 32 (base) … 2112; both ends accepted, the gain scales between them
    lo, hi = (apply_sensor(_flat(0.01), camera=CAM, exposure_s=1e-3, iso=iso,
                           noise=NoiseSwitches.off(), falloff=False) for iso in (32, 2112))
    assert hi.gain_dn_per_e / lo.gain_dn_per_e == pytest.approx(2112 / 32, rel=1e-12)
    with pytest.raises(ParameterError, match=r"iso=1e\+300: expected a value in \[32, 2112\]"):
        apply_sensor(_flat(0.01), camera=CAM, exposure_s=1e-3, iso=1e300)


@pytest.mark.parametrize("field,value", [
    ("f_number", 0), ("f_number", -2), ("bit_depth", 0), ("bit_depth", 17), ("full_well_e", 0),
    ("read_noise_e", -1), ("prnu", -0.1), ("lens_transmittance", 1.5), ("base_iso", 0),
    ("quantum_efficiency", (0.5, 0.5)), ("quantum_efficiency", (0.5, 0.5, 1.5)),
    ("black_level_dn", 2000), ("bayer_pattern", "RGBG"), ("base_gain_dn_per_e", 0),
    ("max_iso", 16), ("max_iso", float("inf")),
])
def test_bad_camera_parameters_one_line_errors(field, value):
    with pytest.raises(ParameterError) as err:
        replace(CAM, **{field: value})
    assert "\n" not in str(err.value) and field in str(err.value)


def test_bad_radiance_is_refused():
    with pytest.raises(ParameterError, match="radiance"):
        apply_sensor(np.zeros((10, 10, 3), np.float32), camera=CAM, exposure_s=1e-3)
    bad = _flat(1.0)
    bad[3, 3, 1] = np.nan
    with pytest.raises(ParameterError, match="radiance"):
        apply_sensor(bad, camera=CAM, exposure_s=1e-3)
    with pytest.raises(ParameterError, match="radiance"):
        apply_sensor(-_flat(1.0), camera=CAM, exposure_s=1e-3)


def test_metadata_records_parameters():
    out = apply_sensor(_flat(0.1), camera=CAM, exposure_s=1e-3, iso=640, seed=9)
    md = out.metadata
    assert md["iso"] == 640 and md["seed"] == 9 and md["camera"] == CAM.name
    assert md["exposure_s"] == 1e-3
    assert md["gain_dn_per_e"] == pytest.approx((1023 - 64) / 4500 * 640 / 32, rel=1e-12)
    assert md["noise"]["row"] is True
