import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.io import read_exr, read_image, read_toml, write_exr, write_png


def test_exr_round_trip_keeps_float32_and_metadata(tmp_path):
    image = np.random.default_rng(0).random((5, 7, 3), dtype=np.float32)
    write_exr(tmp_path / "a.exr", image, {"exposure_s": 1e-3, "leds": ["A"]})
    back, meta = read_exr(tmp_path / "a.exr")
    np.testing.assert_array_equal(back, image)
    assert meta == {"exposure_s": 1e-3, "leds": ["A"]}
    mono = image[..., 0]
    write_exr(tmp_path / "y.exr", mono)
    np.testing.assert_array_equal(read_exr(tmp_path / "y.exr")[0][..., 0], mono)


def test_png_round_trip_rgb_order(tmp_path):
    image = np.zeros((4, 6, 3), np.uint16)
    image[..., 0] = 65535  # red
    write_png(tmp_path / "r.png", image)
    back = read_image(tmp_path / "r.png")
    assert back.dtype == np.uint16 and back[0, 0].tolist() == [65535, 0, 0]


def test_bad_images_are_one_line_parameter_errors(tmp_path):
    import cv2

    with pytest.raises(ParameterError, match="existing image"):
        read_image(tmp_path / "missing.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ParameterError, match="non-empty"):
        read_image(tmp_path / "empty.png")
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    with pytest.raises(ParameterError, match="readable"):
        read_image(tmp_path / "junk.png")
    ok, jpeg = cv2.imencode(".jpg", np.random.default_rng(1).integers(0, 255, (64, 64, 3),
                                                                        dtype=np.uint8))
    (tmp_path / "cut.jpg").write_bytes(jpeg.tobytes()[: len(jpeg) // 2])
    with pytest.raises(ParameterError, match="complete") as err:
        read_image(tmp_path / "cut.jpg", name="--background")
    assert err.value.name == "--background" and "\n" not in str(err.value)


def test_bad_toml_is_a_one_line_error(tmp_path):
    (tmp_path / "c.toml").write_text("[sweep\nname = 1")
    with pytest.raises(ParameterError, match="valid TOML"):
        read_toml(tmp_path / "c.toml")
