"""vlcsim.sensor.encoding: gamma (Eq. 2.1), sRGB and linear code values, and their inverse."""

import colour
import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.sensor import NoiseSwitches, apply_sensor, decode_image
from vlcsim.sensor.encoding import encode

CAM = get_preset("iphone6").cropped(96, 64)


def _ramp(top):
    """A radiance ramp along the columns, 0 … top (W·sr⁻¹·m⁻²), H×W×3."""
    r = np.linspace(0, top, CAM.width, dtype=np.float32)[None, :, None]
    return np.broadcast_to(r, (CAM.height, CAM.width, 3))


@pytest.mark.parametrize("output", ["srgb", "gamma"])
def test_encodings_round_trip_through_colour_science(output):
    out = apply_sensor(_ramp(0.6), camera=CAM, exposure_s=1e-3, iso=800, output=output,
                       bit_depth_out=16, noise=NoiseSwitches.only("quantization"),
                       falloff=False)
    linear = np.clip((out.raw_dn - CAM.black_level_dn)
                     / (CAM.white_level_dn - CAM.black_level_dn), 0, 1)
    assert 0.2 < np.mean(linear == 1) < 0.5  # the ramp crosses saturation
    v = out.image.astype(np.float64) / 65535
    if output == "srgb":
        decoded = colour.cctf_decoding(v, function="sRGB")
    else:
        decoded = colour.gamma_function(v, 2.2)
    # 16-bit code values: the decoded step is at most slope·½/65535 (gamma 2.2: 1.7e-5)
    np.testing.assert_allclose(decoded, linear, atol=3e-5)
    np.testing.assert_allclose(decode_image(out.image, output=output), decoded, atol=1e-12)
    assert out.image.max() == 65535 and out.image.dtype == np.uint16


def test_eq_2_1_gamma_8_bit_on_unsaturated_pixels():
    out = apply_sensor(_ramp(0.6), camera=CAM, exposure_s=1e-3, iso=300, falloff=False,
                       noise=NoiseSwitches.only("quantization"))
    raw = out.raw_dn.astype(float)
    assert raw.max() < CAM.white_level_dn and np.unique(out.image).size > 100  # no clipping
    x = (raw - CAM.black_level_dn) / (CAM.white_level_dn - CAM.black_level_dn)
    np.testing.assert_array_equal(out.image, np.round(255 * x ** (1 / 2.2)).astype(np.uint8))


def test_float_dn_and_integer_dn_encode_alike():
    dn = np.arange(CAM.white_level_dn + 1, dtype=np.uint16)
    kw = dict(black=CAM.black_level_dn, white=CAM.white_level_dn, bits=8, gamma=2.2)
    for output in ("gamma", "srgb", "linear"):
        np.testing.assert_array_equal(encode(dn, output=output, **kw),
                                      encode(dn.astype(np.float32), output=output, **kw))
    np.testing.assert_array_equal(encode(dn, output="raw", **kw), dn)
