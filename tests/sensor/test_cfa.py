"""vlcsim.sensor.cfa: Bayer mosaic and demosaic keep R in channel 0 and B in channel 2."""

from dataclasses import replace

import numpy as np
import pytest

from vlcsim.camera import BAYER_PATTERNS, get_preset
from vlcsim.sensor import NoiseSwitches, apply_sensor
from vlcsim.sensor.cfa import demosaic, mosaic

CAM = get_preset("iphone6").cropped(32, 24)


@pytest.mark.parametrize("pattern", BAYER_PATTERNS)
def test_a_red_only_mosaic_demosaics_to_red(pattern):
    rgb = np.zeros((8, 8, 3), np.float32)
    rgb[..., 0] = 1000.0
    raw = np.empty((8, 8), np.float32)
    mosaic(rgb, np.ones(3, np.float32), pattern, out=raw)
    red_sites = [(i // 2, i % 2) for i, c in enumerate(pattern) if c == "R"]
    assert raw.sum() == 1000.0 * 16 and all(raw[dy::2, dx::2].min() == 1000 for dy, dx in red_sites)
    out = demosaic(raw.astype(np.uint16), pattern)
    inner = out[2:-2, 2:-2]
    np.testing.assert_array_equal(inner[..., 0], 1000)  # red stays in channel 0 …
    np.testing.assert_array_equal(inner[..., 1:], 0)  # … and nowhere else


@pytest.mark.parametrize("pattern", BAYER_PATTERNS)
def test_bayer_sensor_keeps_distinct_unsaturated_colours(pattern):
    cam = replace(CAM, bayer_pattern=pattern)
    rgb = np.array([0.6, 0.35, 0.15], np.float32)  # R > G > B, all well below saturation
    kw = dict(camera=cam, exposure_s=1e-3, iso=100, noise=NoiseSwitches.only("quantization"),
              falloff=False, output="raw")
    flat = np.broadcast_to(rgb, (cam.height, cam.width, 3))
    ref = apply_sensor(flat, **kw)
    bay = apply_sensor(flat, bayer=True, **kw)
    ref_dn = ref.raw_dn[0, 0].astype(float)
    assert ref_dn[0] > ref_dn[1] + 50 > ref_dn[2] + 100 and ref_dn[0] < 0.8 * cam.white_level_dn
    assert bay.raw_dn.shape == (cam.height, cam.width)
    # a flat field demosaics back to the RGB sensor's values exactly (interior pixels)
    np.testing.assert_array_equal(bay.image[2:-2, 2:-2], np.broadcast_to(ref.raw_dn[0, 0],
                                                                          (cam.height - 4,
                                                                           cam.width - 4, 3)))
