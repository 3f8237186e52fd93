"""Scene files: checked as untrusted input before Mitsuba sees them (vlcsim.scene)."""

import os
import subprocess
import sys

import pytest

from vlcsim.errors import ParameterError
from vlcsim.scene import SCENES_DIR, parse_leds, read_scene_xml

WALL_PLAIN = (SCENES_DIR / "wall_plain.xml").read_text()
LED_RADIANCE = '<rgb name="radiance" value="300"/>'
FILM_FILTER = '<rfilter type="box"/>'


def variant(old: str, new: str, text: str = WALL_PLAIN) -> str:
    assert old in text
    return text.replace(old, new, 1)


def write(tmp_path, text, name="scene.xml", mode="w"):
    path = tmp_path / name
    if mode == "wb":
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


BOMB = ('<?xml version="1.0"?><!DOCTYPE scene [<!ENTITY a "aaaaaaaaaa">'
        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]>'
        '<scene version="3.0.0"><string name="x" value="&c;"/></scene>')
EXTERNAL = ('<?xml version="1.0"?><!DOCTYPE scene [<!ENTITY e SYSTEM "file:///etc/passwd">]>'
            '<scene version="3.0.0"><string name="x" value="&e;"/></scene>')

MALFORMED = {
    "truncated": WALL_PLAIN[: len(WALL_PLAIN) // 2],
    "empty": "",
    "binary": bytes(range(256)) * 4,
    "entity bomb": BOMB,
    "external entity": EXTERNAL,
    "float abc": variant('<float name="duty" value="0.5"/>', '<float name="duty" value="abc"/>'),
    "missing value": variant('<float name="duty" value="0.5"/>', '<float name="duty"/>'),
    "led without id": variant('<shape type="rectangle" id="led_tag">', '<shape type="rectangle">',
                              variant('<string name="led_id" value="tag"/>', "")),
    "include": variant("<integrator", '<include filename="/etc/passwd"/>\n    <integrator'),
    "texture outside folder": variant(
        '<rgb name="reflectance" value="0.6"/>',
        '<texture type="bitmap" name="reflectance"><string name="filename" '
        'value="../../etc/hostname"/></texture>'),
    "absolute texture": variant(
        '<rgb name="reflectance" value="0.6"/>',
        '<texture type="bitmap" name="reflectance"><string name="filename" '
        'value="/etc/hostname"/></texture>'),
    "negative radiance": variant(LED_RADIANCE, '<rgb name="radiance" value="-300"/>'),
    "nan radiance": variant(LED_RADIANCE, '<rgb name="radiance" value="nan"/>'),
    "gaussian rfilter": variant(FILM_FILTER, '<rfilter type="gaussian"/>'),
    "no rfilter": variant(FILM_FILTER, ""),
    "stock sensor": variant('<sensor type="vlc_rolling_shutter">', '<sensor type="perspective">'),
    "bad integer": variant('<integer name="width" value="$width"/>',
                           '<integer name="width" value="1.5"/>'),
    "undeclared parameter": variant('value="$max_depth"', 'value="$depth"'),
    "bad lookat": variant('origin="0, 0, 1.5"', 'origin="0, zero, 1.5"'),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_scene_is_a_one_line_error_naming_the_file(tmp_path, case):
    text = MALFORMED[case]
    path = write(tmp_path, text, mode="wb" if isinstance(text, bytes) else "w")
    with pytest.raises(ParameterError) as err:
        parse_leds(path)
    message = str(err.value)
    assert err.value.name == "scene" and str(path) in message
    assert "\n" not in message


def test_gaussian_filter_is_refused_with_the_reason(tmp_path):
    """A gaussian filter spreads a sample over ~2 px: the rows would mix exposure windows."""
    path = write(tmp_path, MALFORMED["gaussian rfilter"])
    with pytest.raises(ParameterError, match="box.*neighbouring rows"):
        read_scene_xml(path)


def test_unknown_plugin_reaches_mitsuba_and_comes_back_as_one_line(tmp_path):
    from vlcsim.camera import get_preset
    from vlcsim.scene import load_scene

    path = write(tmp_path, variant('<bsdf type="diffuse">', '<bsdf type="nosuchbsdf">'))
    with pytest.raises(ParameterError) as err:
        load_scene(path, camera=get_preset("iphone6").scaled(32), spp=1)
    assert str(path) in str(err.value) and "nosuchbsdf" in str(err.value)
    assert "\n" not in str(err.value)


def test_parameters_are_substituted_and_checked(tmp_path):
    root = read_scene_xml(SCENES_DIR / "wall_plain.xml", {"width": 40, "spp": 2},
                          {"ambient": 0.5})
    film = root.find("sensor/film")
    assert film.find("integer[@name='width']").get("value") == "40"
    assert root.find("emitter[@id='ambient']/rgb").get("value") == "0.5"
    assert root.find("default") is None
    with pytest.raises(ParameterError, match="params"):
        read_scene_xml(SCENES_DIR / "wall_plain.xml", params={"nosuch": 1})


def test_bundled_scenes_pass_the_checks():
    for name in ("office", "wall", "wall_plain", "reflection"):
        assert parse_leds(name)


NO_COLOUR = """
import sys
from vlcsim.camera import get_preset
from vlcsim.scene import load_scene
load_scene("wall", camera=get_preset("iphone6").scaled(32), spp=1)
print("colour" in sys.modules)
"""


def test_loading_a_scene_with_its_texture_present_does_not_import_colour():
    assert (SCENES_DIR / "textures" / "wallpaper-v3.png").exists()
    r = subprocess.run([sys.executable, "-c", NO_COLOUR], capture_output=True, text=True,
                       env={**os.environ})
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-1] == "False"


def test_missing_texture_is_generated(tmp_path):
    from vlcsim.io import read_image
    from vlcsim.textures import WALLPAPER_FILE, ensure_textures, wallpaper_albedo

    ensure_textures(tmp_path)
    image = read_image(tmp_path / WALLPAPER_FILE)
    # sRGB-encoded 16-bit albedo: the light stripes (0.75 ± grain) decode back near 0.75
    import colour

    decoded = colour.cctf_decoding(image / 65535.0, function="sRGB")
    assert decoded.shape == wallpaper_albedo().shape
    assert abs(float(decoded.mean()) - float(wallpaper_albedo().mean())) < 1e-3


def test_led_outlines_are_the_emitting_shapes():
    """Office panels: four corners around the centre enclosing the shape's area; the rig's
    discs: a polygon of area πr² (to the 64-gon's 0.16%) around the centre."""
    import numpy as np

    from vlcsim.camera import get_preset
    from vlcsim.scene import load_scene

    def area(poly):
        n = np.cross(poly[1] - poly[0], poly[2] - poly[0])
        n = n / np.linalg.norm(n)
        return abs(sum(np.dot(n, np.cross(poly[i], poly[(i + 1) % len(poly)]))
                       for i in range(len(poly)))) / 2

    for name, camera, k in (("office", get_preset("iphone6").scaled(160, 120), 4),
                            ("luxapose_rig", get_preset("lumia1020").scaled(160, 90), 64)):
        scene = load_scene(name, camera=camera, spp=1)
        for led in scene.leds:
            assert led.outline_m.shape == (k, 3)
            assert np.allclose(led.outline_m.mean(0), led.centre_m, atol=1e-6)
            assert area(led.outline_m) == pytest.approx(led.area_m2, rel=2e-3 if k > 4 else 1e-6)


def test_camera_position_turns_the_rig_domes_towards_the_camera():
    """``camera_position_m`` fills ``$cam_x/y/z``: every dome of ``luxapose_rig`` faces that
    point; a scene that does not declare them (the office) loads the same as without it."""
    import numpy as np

    from vlcsim.camera import get_preset
    from vlcsim.scene import load_scene

    cam = get_preset("lumia1020").scaled(160, 90)
    at = np.array([0.9, -0.4, 0.3])
    for led in load_scene("luxapose_rig", camera=cam, spp=1, camera_position_m=at).leds:
        towards = (at - led.centre_m) / np.linalg.norm(at - led.centre_m)
        assert abs(np.dot(led.normal, towards)) == pytest.approx(1.0, abs=1e-5)
    office = load_scene("office", camera=get_preset("iphone6").scaled(160, 120), spp=1,
                        camera_position_m=at)
    assert len(office.leds) == 4
    with pytest.raises(ParameterError, match="camera_position_m"):
        load_scene("office", camera=get_preset("iphone6").scaled(160, 120), spp=1,
                   camera_position_m=(0.0, np.nan, 1.0))
