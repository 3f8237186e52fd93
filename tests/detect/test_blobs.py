"""LED blobs (vlcsim.detect.blobs): merging of band-split parts, full-resolution masks, centroids."""

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect.blobs import close_along_rows, ellipse_centre, find_blobs
from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
from vlcsim.errors import ParameterError
from vlcsim.waveforms import Constant, Square


def _disc_frame(cam, centre, radius, waveform, *, exposure_s, t0_s=0.0, seed=0):
    f = band_frame(cam, leds=[DiscLed(centre, radius, waveform)], exposure_s=exposure_s,
                   t0_s=t0_s, ambient=0.05, noise_sigma=0.01, seed=seed)
    return to_uint8(f, white=1.0)


# Frame sizes that the downsampling factor does not divide, with each preset's aspect ratio and
# (scaled) row time; the disc sits at the far corner, where a mapping error is largest.
@pytest.mark.parametrize(("preset", "width", "downsample"),
                         [("pixel4", 157, 5), ("lumia1020", 159, 7), ("iphone6", 153, 4)])
def test_banded_disc_centroid_within_half_a_pixel_at_any_band_phase(preset, width, downsample):
    cam = get_preset(preset).scaled(width)
    h, w = cam.height, cam.width
    assert h % downsample and w % downsample
    radius = 14.0
    centre = (w - radius - 2.3, h - radius - 2.6)
    errors = []
    for period_rows in (6.0, 9.0, 13.0):
        f = 1 / (period_rows * cam.row_time_s)
        for k, phase in enumerate(np.linspace(0, 1, 8, endpoint=False)):
            # Exposure 0.3 periods: a dark band of ~0.2 periods, which hides the disc's first or
            # last rows at some phases.
            img = _disc_frame(cam, centre, radius, Square(f), exposure_s=0.3 / f,
                              t0_s=phase / f, seed=k)
            blobs = find_blobs(img, merge_gap_px=period_rows, downsample=downsample)
            assert len(blobs) == 1
            errors.append(np.subtract(blobs[0].centroid_px, centre))
    # The requirement is 0.5 px; edges from whole pixels give about 0.15 px here.
    assert np.abs(errors).max() < 0.3


def test_portrait_frame_gives_the_transposed_blob():
    cam = get_preset("iphone6").scaled(153)
    img = _disc_frame(cam, (60.3, 50.8), 14.0, Square(1 / (9 * cam.row_time_s)),
                      exposure_s=2.7 * cam.row_time_s, t0_s=1e-4)
    land = find_blobs(img, merge_gap_px=9, downsample=4)
    port = find_blobs(np.ascontiguousarray(img.T), readout_axis=1, merge_gap_px=9, downsample=4)
    assert len(land) == len(port) == 1
    assert port[0].centroid_px == land[0].centroid_px[::-1]
    x0, y0, x1, y1 = land[0].bbox_px
    assert port[0].bbox_px == (y0, x0, y1, x1)
    np.testing.assert_array_equal(port[0].mask, land[0].mask.T)


def test_unbanded_disc_mask_is_the_disc():
    cam = get_preset("iphone6").scaled(160)
    centre, radius = (70.4, 61.7), 20.0
    blobs = find_blobs(_disc_frame(cam, centre, radius, Constant(), exposure_s=1e-3),
                       downsample=3)
    assert len(blobs) == 1
    b = blobs[0]
    yy, xx = np.mgrid[0:cam.height, 0:cam.width]
    disc = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= radius ** 2
    x0, y0, x1, y1 = b.bbox_px
    np.testing.assert_array_equal(b.mask, disc[y0:y1, x0:x1])  # full resolution, exact
    assert b.area_px == disc.sum()
    assert np.abs(np.subtract(b.centroid_px, centre)).max() < 0.1


def test_rectangle_is_not_an_ellipse_and_keeps_the_filled_mask_centroid():
    # A banded square whose first rows fall in a dark band: no ellipse fits its straight sides,
    # so the centroid is the filled mask's: exact across the readout axis, and along it off by
    # half the hidden rows.
    lit = np.zeros((40, 40), bool)
    lit[5:35, 5:35] = True
    lit[5:9] = lit[15:19] = lit[25:29] = False  # dark bands; rows 5–8 hide the top edge
    assert ellipse_centre(lit, hidden_rows=10) is None
    img = np.where(lit, 200, 10).astype(np.uint8)
    (b,) = find_blobs(img, merge_gap_px=5, downsample=1)
    assert b.centroid_px == pytest.approx((19.5, 21.5))  # true centre (19.5, 19.5)
    assert b.bbox_px == (5, 9, 35, 35)


def test_ellipse_centre_recovers_a_tilted_ellipse_with_hidden_ends():
    yy, xx = np.mgrid[0:90, 0:100]
    t = np.radians(30)
    dx, dy = xx - 50.3, yy - 44.6
    u, v = dx * np.cos(t) + dy * np.sin(t), -dx * np.sin(t) + dy * np.cos(t)
    lit = (u / 30) ** 2 + (v / 12) ** 2 <= 1  # y extent 44.6 ± 18.3
    lit[40:45] = False  # an interior dark band of 5 rows
    lit[:31] = False  # 4 rows hidden at the top
    assert ellipse_centre(lit, hidden_rows=5) == pytest.approx((50.3, 44.6), abs=0.15)
    lit[:34] = False  # 7 rows hidden: more than one dark band (5 rows) + 1
    assert ellipse_centre(lit, hidden_rows=5) is None


def test_close_along_rows_fills_short_gaps_between_set_pixels_only():
    m = np.array([[0, 1], [1, 0], [0, 0], [0, 0], [1, 1], [0, 0]], bool)
    # Column 0 has a gap of 2 rows, column 1 one of 3; the ends stay open.
    np.testing.assert_array_equal(close_along_rows(m, 2),
                                  [[0, 1], [1, 0], [1, 0], [1, 0], [1, 1], [0, 0]])
    np.testing.assert_array_equal(close_along_rows(m, 3), [[0, 1], [1, 1], [1, 1], [1, 1],
                                                           [1, 1], [0, 0]])
    np.testing.assert_array_equal(close_along_rows(m, 1), m)


def test_band_split_disc_is_one_blob_centred_across_the_readout_axis():
    cam = get_preset("iphone6").scaled(640, 480)
    leds = [DiscLed((150, 120), 30, Square(1000.0, phase_rad=0.3)),
            DiscLed((450, 300), 40, Square(2000.0, phase_rad=1.3)),
            DiscLed((300, 400), 25, Constant())]
    img = to_uint8(band_frame(cam, leds=leds, exposure_s=1e-4, ambient=0.05, noise_sigma=0.01),
                   white=1.0)
    # 1 kHz, 1e-4 s exposure: 15.5-row period with dark bands of ~6 rows inside each disc.
    blobs = find_blobs(img, merge_gap_px=1 / (1000 * cam.row_time_s))
    assert len(blobs) == 3
    for led in leds:
        (b,) = [b for b in blobs if np.hypot(*np.subtract(b.centroid_px, led.centre_px)) < 3]
        assert np.abs(np.subtract(b.centroid_px, led.centre_px)).max() < 0.3
        x0, y0, x1, y1 = b.bbox_px
        assert 2 * led.radius_px - 1 <= x1 - x0 <= 2 * led.radius_px + 1  # widest rows may be dark


def _square_frame(cam, centre, half, waveform, *, exposure_s, t0_s, seed, gamma=2.2):
    """A flat square LED (side 2·half px, exact pixel coverage) on a dark background."""
    from vlcsim.detect.synthetic import row_means

    def coverage(n, lo, hi):
        i = np.arange(n)
        return np.clip(np.minimum(i + 0.5, hi) - np.maximum(i - 0.5, lo), 0.0, 1.0)

    m = row_means(waveform, cam, exposure_s=exposure_s, t0_s=t0_s)
    cy = coverage(cam.height, centre[1] - half, centre[1] + half)
    cx = coverage(cam.width, centre[0] - half, centre[0] + half)
    f = 0.05 + (cy * m)[:, None] * cx[None, :]
    f = f + np.random.default_rng(seed).normal(0.0, 0.01, f.shape)
    return to_uint8(f, white=1.0, gamma=gamma)


def test_banded_square_edges_lie_in_their_intervals_and_its_size_fixes_the_centroid():
    from vlcsim.detect import detect
    from vlcsim.detect.blobs import fit_extent

    cam = get_preset("iphone6").scaled(160, 120)
    rng = np.random.default_rng(0)
    one_hidden, detector, both_hidden = [], [], 0
    for period_rows in (5.0, 7.0, 9.0):
        f = 1 / (period_rows * cam.row_time_s)
        for k in range(8):
            centre = (80.3, 60.0 + rng.uniform(-0.5, 0.5))
            half = 25.0 + rng.uniform(0.0, 1.0)
            img = _square_frame(cam, centre, half, Square(f), exposure_s=0.3 / f,
                                t0_s=k / 8 / f, seed=k, gamma=1.0)
            (d,) = detect(img, camera=cam, candidates_hz=[f])
            assert d.centroid_method == "mask"
            (lo0, hi0), (lo1, hi1) = d.readout_edges_px
            e0, e1 = centre[1] - half, centre[1] + half
            # Every edge lies in its interval, to within the partly covered row the threshold reads.
            assert lo0 - 1 <= e0 <= hi0 + 1 and lo1 - 1 <= e1 <= hi1 + 1
            for (lo, hi), hidden in zip(d.readout_edges_px, d.readout_edges_hidden, strict=True):
                assert (hi - lo > 0.5) == hidden  # a hard edge is one position, a hidden a band
            t0, t1 = fit_extent(d.readout_edges_px, 2 * half)
            assert t1 - t0 == pytest.approx(2 * half)
            if all(d.readout_edges_hidden):
                both_hidden += 1  # only t0 + t1 is fixed within the two bands: not asserted
                continue
            one_hidden.append((t0 + t1) / 2 - centre[1])
            detector.append(d.centroid_px[1] - centre[1])
    assert both_hidden < 16 and len(one_hidden) >= 8
    # With one hard edge the true size places the hidden one: 0.26 px mean (0.67 max) here, where
    # the mask centroid is off by 0.59 mean (2.0 max); what remains is the hard edge's sub-row
    # position.
    assert np.mean(np.abs(one_hidden)) < 0.35 and np.max(np.abs(one_hidden)) < 0.8
    assert np.mean(np.abs(one_hidden)) < 0.5 * np.mean(np.abs(detector))


def test_fit_extent_takes_the_middle_of_the_feasible_edges():
    from vlcsim.detect.blobs import fit_extent

    bounds = ((10.0, 16.0), (60.0, 60.0))  # first edge hidden in a dark band, last edge hard
    assert fit_extent(bounds, 47.0, slack_px=0.0) == pytest.approx((13.0, 60.0))
    assert fit_extent(bounds, 52.0, slack_px=0.0) is None  # longer than the edges allow
    both = ((10.0, 14.0), (58.0, 62.0))
    assert fit_extent(both, 50.0, slack_px=0.0) == pytest.approx((11.0, 61.0))  # t0 in [10, 12]
    assert fit_extent(both, 46.0, slack_px=0.0) == pytest.approx((13.0, 59.0))  # t0 in [12, 14]
    assert fit_extent(both, 53.0, slack_px=0.0) is None  # [10, 14] ∩ [5, 9] is empty …
    assert fit_extent(both, 53.0, slack_px=1.0) == pytest.approx((9.5, 62.5))  # … within a row


def _tilted_square_frame(cam, centre, half, angle_rad, waveform, *, exposure_s, t0_s, seed,
                         supersample=8):
    """A square LED (side 2·half px) turned by ``angle_rad``, banded by ``waveform``; pixel
    coverage by supersampling, γ 2.2."""
    from vlcsim.detect.synthetic import row_means

    o = (np.arange(supersample) + 0.5) / supersample - 0.5
    ys = (np.arange(cam.height)[:, None] + o).ravel()
    xs = (np.arange(cam.width)[:, None] + o).ravel()
    x, y = np.meshgrid(xs - centre[0], ys - centre[1])
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    inside = (np.abs(x * c + y * s) <= half) & (np.abs(y * c - x * s) <= half)
    cover = inside.reshape(cam.height, supersample, cam.width, supersample).mean((1, 3))
    m = row_means(waveform, cam, exposure_s=exposure_s, t0_s=t0_s)
    f = 0.05 + cover * m[:, None] + np.random.default_rng(seed).normal(0.0, 0.01, cover.shape)
    return to_uint8(f, white=1.0, gamma=2.2)


def test_a_mapped_rectangle_takes_the_mask_centroid_where_an_ellipse_fits_its_rows():
    """A small tilted banded square whose lit rows pass the ellipse test: the ellipse's centre is
    0.8 px off along the readout axis; told the LED is a rectangle, the detector takes the filled
    mask's centroid (0.1 px off), and a disc outline keeps the ellipse."""
    from vlcsim.detect import detect

    cam = get_preset("iphone6").scaled(160, 120)
    f = 1 / (6.0 * cam.row_time_s)
    centre = (80.47, 60.27)
    img = _tilted_square_frame(cam, centre, 8.75, 1.19, Square(f), exposure_s=0.3 / f,
                               t0_s=9 / 24 / f, seed=9)
    (plain,) = detect(img, camera=cam, candidates_hz=[f])
    (disc,) = detect(img, camera=cam, candidates_hz=[f], outlines={0: "disk"})
    (rect,) = detect(img, camera=cam, candidates_hz=[f], outlines={0: "rectangle"})
    assert plain.centroid_method == disc.centroid_method == "ellipse"
    assert disc.centroid_px == plain.centroid_px
    assert rect.centroid_method == "mask"
    (blob,) = find_blobs(img, merge_gap_px=6.0, downsample=1)
    assert rect.centroid_px == pytest.approx(blob.with_mask_centroid().centroid_px)
    along = lambda d: abs(d.centroid_px[1] - centre[1])  # noqa: E731
    assert along(rect) < 0.2 < 0.5 < along(plain)
    with pytest.raises(ParameterError, match="outlines"):
        detect(img, camera=cam, candidates_hz=[f], outlines={0: "hexagon"})


def _two_leds_frame(dim_level, *, seed=0):
    """A bright downlight and a dim banded panel-sized disc, 8-bit, in a dark room."""
    cam = get_preset("iphone6").scaled(320)
    f = 1 / (12 * cam.row_time_s)
    leds = [DiscLed((80.0, 60.0), 8.0, Square(f)), DiscLed((220.0, 150.0), 30.0, Square(1.3 * f),
                                                           level=dim_level)]
    frame = band_frame(cam, leds=leds, exposure_s=0.3 / f, ambient=0.004, noise_sigma=0.002,
                       seed=seed)
    return to_uint8(frame, white=1.0), leds


@pytest.mark.parametrize("dim_level", [0.03, 0.05])
def test_a_dim_led_beside_a_bright_one_is_found_at_a_further_level(dim_level):
    # The frame's level, a quarter of the way from its median to the bright LED's peak, is above
    # the dim LED's whole image: only the search at a level set by what is left finds it.
    img, (bright, dim) = _two_leds_frame(dim_level)
    median = float(np.median(img))
    x, y = map(int, dim.centre_px)
    assert img[y - 31:y + 32, x - 31:x + 32].max() < median + 0.25 * (img.max() - median)
    blobs = find_blobs(img, merge_gap_px=12)
    centres = sorted(tuple(np.round(b.centroid_px)) for b in blobs)
    assert len(blobs) == 2, centres
    found = min(blobs, key=lambda b: np.hypot(*np.subtract(b.centroid_px, dim.centre_px)))
    assert np.hypot(*np.subtract(found.centroid_px, dim.centre_px)) < 1.5
    # A given threshold is one level: the dim LED stays unseen.
    assert len(find_blobs(img, merge_gap_px=12, threshold=median + 0.25 * (img.max() - median))) == 1


def test_specks_on_a_dark_wall_make_no_blob():
    # Isolated bright pixels (a render's fireflies, hot pixels) that the merge along the readout
    # axis would chain into tall thin blobs are not an emitter's image.
    img, _ = _two_leds_frame(0.05)
    rng = np.random.default_rng(3)
    specks = img.copy()
    ys, xs = rng.integers(0, img.shape[0], 400), rng.integers(0, 140, 400)
    specks[ys, xs] = 40
    blobs = find_blobs(specks, merge_gap_px=12)
    assert len(blobs) == 2
    assert all(b.bbox_px[0] > 20 or b.area_px > 150 for b in blobs)


def test_a_bright_leds_glow_is_not_a_second_led():
    # A wide dim halo around the bright LED (lens glow) reaches past its band period: it is the
    # blob's halo, masked with it, not an LED of its own.
    img, (bright, _) = _two_leds_frame(0.05)
    yy, xx = np.mgrid[:img.shape[0], :img.shape[1]]
    r = np.hypot(xx - bright.centre_px[0], yy - bright.centre_px[1])
    halo = np.where((r > 22) & (r < 34), 30.0, 0.0)
    glowing = np.clip(img + halo, 0, 255).astype(np.uint8)
    blobs = find_blobs(glowing, merge_gap_px=12)
    assert len(blobs) == 2
