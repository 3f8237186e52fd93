"""The basis in one pass (light-group integrator) against K + 1 separate renders.

With the same seed both methods sample the same paths (the integrator draws Mitsuba's ``path``
random numbers in the same order, and sampling does not depend on emitted power), so the images
agree to float32 rounding. With independent seeds they agree within Monte Carlo noise: the
statistic is ``z = mean(d)/sqrt(mean(d²)/N)`` of the pixel differences ``d`` (channels summed) over
each half of the image, pixels being independent samples; the same statistic flags a group that
got another LED's light or the ambient light counted twice.
"""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError
from vlcsim.render import launch, limits, render, render_basis
from vlcsim.render.strategies import BASIS_METHODS, light_group_integrator
from vlcsim.scene import load_scene
from vlcsim.variant import mitsuba
from vlcsim.waveforms import Constant

from ..scene_xml import rolling_shutter_scene

CAM = get_preset("iphone6").scaled(32, 24)
TINY = CameraPreset(name="one_pass_test", width=32, height=24, fx_px=32.0, fy_px=32.0,
                    cx_px=15.5, cy_px=11.5, row_time_s=1e-4, exposure_s=3e-4)
Z_MAX = 4.5  # |z| bound per group and image half under agreement (8 z-scores per comparison)


def _led(led_id: str, x: float, y: float, z: float, level: float, facing_camera: bool) -> str:
    turn = '<rotate x="1" angle="180"/>' if facing_camera else ""
    return f"""
    <shape type="rectangle" id="led_{led_id}">
        <transform name="to_world"><scale x="0.1" y="0.1"/>{turn}
            <translate x="{x}" y="{y}" z="{z}"/></transform>
        <emitter type="area"><texture type="vlc_led" name="radiance">
            <string name="led_id" value="{led_id}"/> <rgb name="radiance" value="{level:g}"/>
            <string name="waveform" value="square"/> <float name="frequency_hz" value="500"/>
        </texture></emitter>
    </shape>"""


# A diffuse wall 1 m in front of the camera, lit from the left by LED L and from the right by
# LED R (both out of view), LED V seen directly in front of it, and a constant environment as
# the ambient light (about as bright on the wall as each LED).
LIT_WALL = f"""
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="180"/>
            <translate x="0" y="0" z="1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    {_led("L", -0.6, 0.0, 0.3, 60, False)}
    {_led("R", 0.6, 0.0, 0.3, 60, False)}
    {_led("V", 0.15, 0.1, 0.9, 5, True)}
    <emitter type="constant"><rgb name="radiance" value="0.5"/></emitter>
"""

# An LED filling the view (one sample per pixel reads V exactly) and a second LED behind the
# camera facing away from everything: no other emitter.
VIEW_FILLING = f"""
    <shape type="rectangle" id="led_F">
        <transform name="to_world"><scale x="5" y="5"/><rotate x="1" angle="180"/>
            <translate x="0" y="0" z="1"/></transform>
        <emitter type="area"><texture type="vlc_led" name="radiance">
            <string name="led_id" value="F"/> <rgb name="radiance" value="300"/>
            <string name="waveform" value="square"/> <float name="frequency_hz" value="500"/>
        </texture></emitter>
    </shape>
    {_led("B", 0.0, 0.0, -1.0, 80, True)}
"""


def _scene(tmp_path, shapes: str, *, max_depth: int, spp: int = 4, name: str = "scene"):
    path = tmp_path / f"{name}.xml"
    path.write_text(rolling_shutter_scene(shapes, width=TINY.width, height=TINY.height, spp=spp,
                                          fx=TINY.fx_px, max_depth=max_depth))
    return load_scene(path, camera=TINY, spp=spp, max_depth=max_depth)


def _groups(basis) -> dict:
    return {**basis.leds, None: basis.ambient}


def _z(a, b) -> list[float]:
    """z of the mean pixel difference ``a − b`` over each half (left, right) of the image."""
    out = []
    for half in (slice(0, a.shape[1] // 2), slice(a.shape[1] // 2, None)):
        d = (a[:, half].astype(np.float64) - b[:, half]).sum(axis=-1).ravel()
        rms = np.sqrt(np.mean(d**2))
        out.append(0.0 if rms == 0 else float(d.mean() / (rms / np.sqrt(d.size))))
    return out


@pytest.mark.slow
def test_one_pass_equals_the_separate_renders_for_the_same_seed():
    """Office (4 LEDs, a window): each group is the render with only that LED (or only the
    window) on, to float32 rounding, and the LEDs' images are not one another's."""
    office = load_scene("office", camera=CAM, spp=2)
    one = render_basis(office, seed=9)
    separate = render_basis(office, seed=9, method="separate")
    assert one.metadata["method"] == "one-pass" and separate.metadata["method"] == "separate"
    assert list(one.leds) == list(separate.leds) == ["A", "B", "C", "D"]
    for key, image in _groups(one).items():
        ref = _groups(separate)[key]
        assert image.dtype == np.float32 and image.shape == ref.shape == (24, 32, 3)
        np.testing.assert_allclose(image, ref, rtol=1e-5, atol=1e-5 * float(ref.max()))
    assert one.ambient.mean() > 0.05
    for a, b in (("A", "B"), ("A", "C"), ("B", "D")):
        assert np.abs(one.leds[a] - one.leds[b]).max() > 0.1 * one.leds[a].max()


@pytest.mark.slow
def test_one_pass_agrees_with_separate_renders_within_noise(tmp_path):
    """Independent seeds: every group's mean over each image half is the separate render's within
    Monte Carlo noise (|z| < 4.5); the same test flags LED L's light taken for LED R's (|z| > 6 on
    both halves) and the ambient light added to an LED's group (|z| > 6)."""
    scene = _scene(tmp_path, LIT_WALL, max_depth=3)
    one = _groups(render_basis(scene, seed=101))
    separate = _groups(render_basis(scene, seed=202, method="separate"))
    for key in one:
        assert one[key].mean() > 0.05, key  # every group has light in view
        assert max(map(abs, _z(one[key], separate[key]))) < Z_MAX, key
    assert min(map(abs, _z(one["L"], separate["R"]))) > 6.0  # swapped LEDs are seen
    assert min(map(abs, _z(one["L"] + one[None], separate["L"]))) > 6.0  # double ambient too


@pytest.mark.slow
def test_sum_of_groups_is_the_render_with_every_emitter_on(tmp_path):
    """Linearity: Σ groups equals a single-pass render with every LED at m = 1 and the ambient
    on, within Monte Carlo noise for independent seeds (to float32 rounding for the same seed)."""
    scene = _scene(tmp_path, LIT_WALL, max_depth=3)
    on = {led.led_id: Constant(1.0) for led in scene.leds}
    total = sum(_groups(render_basis(scene, seed=31)).values())
    assert max(map(abs, _z(total, render(scene, seed=32, waveforms=on).radiance))) < Z_MAX
    np.testing.assert_allclose(total, render(scene, seed=31, waveforms=on).radiance,
                               rtol=1e-4, atol=1e-5 * float(total.max()))


def test_view_filling_led_reads_its_radiance_in_its_own_group(tmp_path):
    """Closed form: an LED filling the view reads its declared 300 exactly in its group; the
    other LED (facing away) and the ambient group (no other emitter) are exactly zero."""
    scene = _scene(tmp_path, VIEW_FILLING, max_depth=2, spp=1)
    basis = render_basis(scene, seed=4)
    assert np.all(basis.leds["F"] == np.float32(300.0))
    assert not basis.leds["B"].any() and not basis.ambient.any()


@pytest.mark.slow
def test_tiled_one_pass_equals_separate_renders(monkeypatch):
    """Blocks of rows bounded by film values: three launches of 8 rows (the separate renders in
    the same three blocks, by samples) give the same images as the separate renders."""
    office = load_scene("office", camera=CAM, spp=2)
    seeds = []
    monkeypatch.setattr(launch, "block_seed", lambda seed, block: seeds.append(block) or
                        (seed * 65_537 + block) % 2**32)
    values = CAM.width * CAM.height * (3 * 6 + 1)  # 5 groups + the film's RGB and weight
    monkeypatch.setattr(launch, "VALUES_PER_BLOCK", values // 3 + 1)
    one = _groups(render_basis(office, seed=8))
    assert seeds == [0, 1, 2]
    monkeypatch.setattr(launch, "SAMPLES_PER_BLOCK", CAM.width * CAM.height * 2 // 3)
    separate = _groups(render_basis(office, seed=8, method="separate"))
    assert seeds == [0, 1, 2] * 6
    for key, image in one.items():
        np.testing.assert_allclose(image, separate[key], rtol=1e-5,
                                   atol=1e-5 * float(separate[key].max()))


def _digest(basis) -> str:
    return hashlib.sha256(b"".join(img.tobytes() for img in _groups(basis).values())).hexdigest()


@pytest.mark.slow
def test_same_seed_same_bytes_in_two_processes():
    """The one-pass basis is deterministic: the same seed gives the same bytes, here and in a new
    process; another seed gives other bytes."""
    office = load_scene("office", camera=CAM, spp=2)
    here = _digest(render_basis(office, seed=13))
    assert _digest(render_basis(office, seed=13)) == here
    assert _digest(render_basis(office, seed=14)) != here
    code = ("import hashlib; from vlcsim.render import render_basis; "
            "from vlcsim.camera import get_preset; from vlcsim.scene import load_scene; "
            "b = render_basis(load_scene('office', camera=get_preset('iphone6').scaled(32, 24), "
            "spp=2), seed=13); print(hashlib.sha256(b''.join(i.tobytes() for i in "
            "[*b.leds.values(), b.ambient])).hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == here


@pytest.mark.slow
def test_bad_method_and_groups_are_one_line_errors(tmp_path):
    assert set(BASIS_METHODS) == {"one-pass", "separate"}
    office = load_scene("office", camera=CAM, spp=1)
    with pytest.raises(ParameterError, match="method"):
        render_basis(office, method="fast")
    integrator = light_group_integrator(office)
    assert integrator is light_group_integrator(office)  # cached with the scene
    assert integrator.aov_names()[:4] == ["g0.R", "g0.G", "g0.B", "g1.R"]
    with pytest.raises(ParameterError, match="emitters"):
        integrator.set_groups(list(office.mi_scene.emitters())[:2])
    path = tmp_path / "direct.xml"
    path.write_text(rolling_shutter_scene(VIEW_FILLING, width=8, height=6, spp=1, fx=8.0)
                    .replace('<integrator type="path"><integer name="max_depth" '
                             'value="$max_depth"/></integrator>', '<integrator type="direct"/>'))
    direct = load_scene(path, camera=TINY.scaled(8, 6), spp=1, max_depth=1)
    with pytest.raises(ParameterError, match="path"):
        render_basis(direct, method="one-pass")
    assert render_basis(direct, method="separate").leds["F"].max() == pytest.approx(300.0)


def test_group_lookup_does_not_depend_on_the_emitters_creation_order():
    """Mitsuba creates a scene's emitters in parallel, so their registry ids come in any order:
    an emitter whose id is above every LED's (a window created last) is ambient, not the LED
    with the highest id (the lookup once clipped the id to the table and gave it that LED)."""
    import drjit as dr

    mi = mitsuba()
    office = load_scene("office", camera=CAM, spp=1)
    by_id = sorted(office.mi_scene.emitters(),
                   key=lambda e: int(dr.reinterpret_array(mi.UInt32, mi.EmitterPtr(e))[0]))
    integrator = mi.load_dict({"type": "vlc_light_groups", "groups": 5})
    integrator.set_groups(by_id[:4])
    groups = [int(integrator._group(mi.EmitterPtr(e), True)[0]) for e in by_id]
    assert groups == [0, 1, 2, 3, 4]
    assert int(integrator._group(dr.zeros(mi.EmitterPtr, 1), True)[0]) == 4  # no emitter


def test_memory_estimate_counts_the_light_group_film():
    """A basis adds one light-group launch's film (3·(K + 2) + 1 values a pixel, 12 bytes each,
    at most VALUES_PER_BLOCK of them); a plain render does not."""
    cam = get_preset("iphone6").scaled(160, 120)
    pixels = cam.width * cam.height
    plain = limits.render_bytes(cam, 4)
    k4 = limits.render_bytes(cam, 4, images=2 * 4 + 2)
    assert k4 - plain == (10 - 1) * pixels * limits.BYTES_PER_IMAGE_PIXEL + 12 * pixels * (3 * 6 + 1)
    big = get_preset("iphone6")  # full size, 32 LEDs: the film is capped by the tiling
    k32 = limits.render_bytes(big, 4, images=2 * 32 + 2)
    assert k32 - limits.render_bytes(big, 4) == ((66 - 1) * big.width * big.height
                                                 * limits.BYTES_PER_IMAGE_PIXEL
                                                 + 12 * launch.VALUES_PER_BLOCK)


def test_light_group_integrator_refuses_bad_properties():
    mi = mitsuba()
    from vlcsim.plugins.integrators import light_groups

    light_groups.register(mi)
    for props in ({"groups": 0}, {"max_depth": 0}, {"rr_depth": 0}):
        with pytest.raises(Exception, match=next(iter(props))):
            mi.load_dict({"type": light_groups.PLUGIN_NAME, **props})
