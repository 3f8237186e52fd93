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


def test_oversized_header_is_refused_before_decoding(tmp_path):
    import struct
    import zlib

    from vlcsim.io import MAX_IMAGE_BYTES, WORKING_BYTES_PER_PIXEL

    def png(path, width, height, colour_type):
        def chunk(kind, data):
            return (struct.pack(">I", len(data)) + kind + data
                    + struct.pack(">I", zlib.crc32(kind + data)))
        ihdr = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
        path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
        return path

    # Gray 8-bit: 1 + 12 bytes per pixel. The most rows under the bound pass the check (and then
    # fail to decode: the file has no pixel data); one row more is refused from the header.
    width = 12000
    rows = MAX_IMAGE_BYTES // (width * (1 + WORKING_BYTES_PER_PIXEL))
    with pytest.raises(ParameterError, match="readable"):
        read_image(png(tmp_path / "ok.png", width, rows, 0))
    with pytest.raises(ParameterError, match=f"header says {width}×{rows + 1} pixels"):
        read_image(png(tmp_path / "big.png", width, rows + 1, 0))
    with pytest.raises(ParameterError, match="GiB decoded") as err:
        read_image(png(tmp_path / "bomb.png", 40000, 30000, 2), name="--background")
    assert err.value.name == "--background" and "\n" not in str(err.value)
