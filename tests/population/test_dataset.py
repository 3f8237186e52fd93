"""Population datasets: reproducible bytes, labels that agree with the renders, a COCO export a
COCO reader loads, a validator, and the physics of the auto-exposure and the predicted SNR."""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.io import read_image
from vlcsim.population import dataset as pd


def _files(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()
            and p.name not in ("manifest.json", "card.md", "card.png")}


def _labels(root: Path) -> list[dict]:
    from vlcsim.score import load_population

    return load_population(root)[1]


@pytest.mark.slow
def test_the_same_seed_gives_the_same_bytes(tiny_dataset, tiny_config, tmp_path):
    root, manifest = tiny_dataset
    again = pd.write_population(tiny_config, tmp_path / "again")
    assert _files(root) == _files(tmp_path / "again")
    strip = ("cost", "provenance")
    assert {k: v for k, v in manifest.items() if k not in strip} == \
        {k: v for k, v in again.items() if k not in strip}
    assert len(manifest["images"]) == tiny_config.images
    assert not list(tmp_path.glob(".again.partial-*"))        # renamed into place


def test_labels_agree_with_the_renders(tiny_dataset):
    """Each visible LED's mask centroid is its projected core's (a rasterized pinhole outline);
    a tag that nothing hides has its projected centre there too."""
    root, _ = tiny_dataset
    checked = 0
    for lab in _labels(root):
        label_map = read_image(root / lab["mask"])
        assert label_map.shape == (lab["height"], lab["width"])
        for led in lab["leds"]:
            ys, xs = np.nonzero(label_map == led["mask_value"])
            assert xs.size == led["area_px"] == led["strata"]["pixels"]
            if not led["visible"]:
                assert led["centroid_px"] is None or led["truncated"]
                continue
            assert led["mask_centroid_px"] == pytest.approx([xs.mean(), ys.mean()])
            rho = np.sqrt(led["area_px"] / np.pi)
            if led["role"] == "tag" and not led["truncated"]:
                assert np.hypot(*np.subtract(led["centroid_px"], led["mask_centroid_px"])) \
                    <= 0.5 + 0.1 * rho
                checked += 1
            if led["truncated"]:
                assert led["centroid_px"] == led["mask_centroid_px"]
    assert checked >= 4


def test_portrait_images_are_the_sensor_image_turned_clockwise(tiny_dataset):
    root, _ = tiny_dataset
    labels = _labels(root)
    portrait = [lab for lab in labels if lab["portrait"]]
    assert portrait and any(not lab["portrait"] for lab in labels)
    for lab in portrait:
        cam = lab["camera"]
        assert (lab["width"], lab["height"]) == (cam["height"], cam["width"])
        assert lab["readout_axis"] == 1


def test_strata_are_consistent(tiny_dataset):
    root, _ = tiny_dataset
    for lab in _labels(root):
        pose = np.asarray(lab["world_from_camera"])
        for led in lab["leds"]:
            s = led["strata"]
            assert s["distance_m"] == pytest.approx(np.linalg.norm(np.subtract(led["centre_m"],
                                                                                pose[:3, 3])))
            assert 0 <= s["incidence_deg"] <= 180
            if led["role"] == "tag" and led["visible"]:
                # band periods across the blob = rows · f · τ_row
                assert s["periods"] == pytest.approx(s["rows"] * led["frequency_hz"]
                                                     * lab["row_time_s"])
                assert led["channel"] in lab["candidates_hz"]
                low, high = led["channel_hz"]
                assert low < lab["candidates_hz"][led["channel"]] < high


def test_coco_export_loads_with_pycocotools(tiny_dataset):
    from pycocotools import mask as mask_utils
    from pycocotools.coco import COCO

    root, _ = tiny_dataset
    coco = COCO(str(root / "coco.json"))
    labels = _labels(root)
    visible = [(n, led) for n, lab in enumerate(labels) for led in lab["leds"]
               if led["visible"] and led["role"] in ("tag", "data", "foreign")]
    assert len(coco.getAnnIds()) == len(visible) > 0
    tag_cat = coco.getCatIds(catNms=["tag"])[0]
    for ann in coco.loadAnns(coco.getAnnIds()):
        lab = labels[ann["image_id"] - 1]
        led = next(d for d in lab["leds"] if d["led_id"] == ann["attributes"]["led_id"])
        decoded = mask_utils.decode(ann["segmentation"]).astype(bool)
        assert np.array_equal(decoded, read_image(root / lab["mask"]) == led["mask_value"])
        assert ann["area"] == led["area_px"]
        x, y, w, h = ann["bbox"]
        assert [x, y, x + w, y + h] == led["bbox_px"]
        if ann["category_id"] == tag_cat:
            assert ann["attributes"]["frequency_hz"] == led["frequency_hz"]
            assert ann["keypoints"][:2] == pytest.approx(np.add(led["centroid_px"], 0.5))


def test_validate_finds_a_modified_image(tiny_dataset, tmp_path):
    import shutil

    root, _ = tiny_dataset
    assert pd.validate(root) == []
    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    lab = json.loads((copy / "labels" / "000000.json").read_text())
    image = copy / lab["image"]
    image.write_bytes(image.read_bytes()[:-10])
    assert any("checksum mismatch" in p for p in pd.validate(copy))


def test_a_non_empty_folder_is_refused(tiny_config, tmp_path):
    (tmp_path / "mine.txt").write_text("user data")
    for overwrite in (False, True):
        with pytest.raises(ParameterError, match="'mine.txt', which vlcsim did not write"):
            pd.write_population(tiny_config, tmp_path, overwrite=overwrite)
    assert (tmp_path / "mine.txt").read_text() == "user data"


def test_a_rerun_is_refused_unless_overwrite_which_removes_only_the_old_files(
        tiny_config, tmp_path, monkeypatch):
    """The folder mechanics without rendering: the first run's files are recorded; a rerun is
    refused; with overwrite only the recorded files go (none of the first run's is left stale),
    and a run holding the lock keeps every other run out."""
    from vlcsim.folders import FolderLock

    def fake(files):
        def write(config, out, **kw):
            for name in files:
                (out / name).parent.mkdir(parents=True, exist_ok=True)
                (out / name).write_text(name)
            return {"fake": files}
        return write

    out = tmp_path / "pop"
    monkeypatch.setattr(pd, "_write_population", fake(["manifest.json", "images/000000.jpg",
                                                       "images/000001.jpg"]))
    pd.write_population(tiny_config, out)
    assert sorted(p.name for p in (out / "images").iterdir()) == ["000000.jpg", "000001.jpg"]
    monkeypatch.setattr(pd, "_write_population", fake(["manifest.json", "images/000000.png"]))
    with pytest.raises(ParameterError, match="pass --overwrite"):
        pd.write_population(tiny_config, out)
    assert pd.write_population(tiny_config, out, overwrite=True) == {
        "fake": ["manifest.json", "images/000000.png"]}
    assert sorted(p.name for p in (out / "images").iterdir()) == ["000000.png"]
    assert not list(tmp_path.glob(".pop.partial-*"))
    with FolderLock(out), pytest.raises(ParameterError, match="no other vlcsim run"):
        pd.write_population(tiny_config, out, overwrite=True)


def test_validate_reports_stale_files_and_paths_out_of_the_folder(tiny_dataset, tmp_path):
    import shutil

    root, _ = tiny_dataset
    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    lab = json.loads((copy / "labels" / "000000.json").read_text())
    shutil.copy(copy / lab["image"], copy / "images" / "999999.png")
    assert pd.validate(copy) == ["images/999999.png: not in the manifest (a stale or foreign "
                                 "file)"]
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["images"][0]["labels"] = "../../" + str(root / "labels" / "000000.json")
    (copy / "manifest.json").write_text(json.dumps(manifest))
    problems = pd.validate(copy)
    assert any("inside the folder" in p for p in problems) and all("\n" not in p for p in problems)


def test_card_lists_the_population(tiny_dataset):
    root, manifest = tiny_dataset
    card = (root / "card.md").read_text()
    assert f"| images / rooms | {len(manifest['images'])} / {len(manifest['rooms'])} |" in card
    assert (root / "card.png").stat().st_size > 1000


def test_auto_exposure_fills_the_brightest_pixels_to_the_target():
    from vlcsim.sensor.radiometry import photons_per_radiance

    camera = get_preset("generic640").scaled(64)
    radiance = np.full((camera.height, camera.width, 3), 0.01, np.float32)
    radiance[:4, :4] = 5.0                     # 16 bright pixels: above the 99.9th percentile
    t = pd.auto_exposure(radiance, camera, iso=100, low_s=1e-6, high_s=1.0)
    electrons = 5.0 * (photons_per_radiance(camera, t) * np.asarray(camera.quantum_efficiency)).mean()
    assert electrons == pytest.approx(pd.AUTO_EXPOSURE_FILL * camera.saturation_capacity_e(100),
                                      rel=1e-6)
    assert pd.auto_exposure(radiance, camera, iso=100, low_s=1e-6, high_s=1e-5) == 1e-5  # clipped


def test_predicted_snr_matches_the_detector_statistic_on_simulated_noise():
    """A uniform banded blob on a dark frame, no optics or ISP: the predicted SNR is the mean of
    the detector's SNR (Eq. 3.6 on the luma row profile of the 8-bit image) over noise draws,
    within 1.5 dB, dim (noise-limited) and bright (limited by the profile's own floor). ISO 800:
    the ADC's step (84 e⁻) is below the shot noise, so rounding acts as noise."""
    from dataclasses import replace
    from types import SimpleNamespace

    from vlcsim.detect.background import detrend, profile, to_gray
    from vlcsim.detect.spectrum import analyze
    from vlcsim.render.binning import binned_means, sub_rows
    from vlcsim.render.frames import Basis, compose
    from vlcsim.sensor import NoiseSwitches, apply_sensor
    from vlcsim.waveforms import Square

    camera = replace(get_preset("generic640").scaled(160), prnu=0.0, dsnu_e=0.0, column_fpn_e=0.0,
                     vignetting_corner=1.0)
    exposure = 2e-4
    timing = camera.rolling_shutter(exposure_s=exposure)
    h, w = camera.height, camera.width
    mask = np.zeros((h, w), bool)
    mask[30:90, 60:100] = True
    from vlcsim.sensor.radiometry import photons_per_radiance

    per_radiance = (photons_per_radiance(camera, exposure) * np.asarray(camera.quantum_efficiency)).mean()
    iso = 800.0
    tone = Square(700.0, duty=0.5)
    noise = NoiseSwitches(prnu=False, dsnu=False, column=False)
    for fill in (0.05, 0.3):
        led = np.zeros((h, w, 3), np.float32)
        led[mask] = fill * camera.saturation_capacity_e(iso) / per_radiance
        basis = Basis(leds={"T": led}, ambient=np.zeros_like(led), metadata={})
        predicted = pd.predicted_snr_db(SimpleNamespace(led_id="T"), basis, {"T": tone}, mask,
                                        camera=camera, timing=timing, iso=iso)
        # a binned preset's rows average their native sub-rows' windows, as the dataset composes
        radiance = compose(basis, {"T": binned_means(tone, timing, sub_rows(camera))})
        measured = []
        for seed in range(12):
            image = apply_sensor(radiance, camera=camera, exposure_s=exposure, iso=iso, seed=seed,
                                 noise=noise, falloff=False).image
            x = profile(to_gray(image) / 255, mask=mask)
            measured.append(analyze(detrend(x), row_time_s=camera.row_time_s,
                                    candidates_hz=[700.0]).snr_db[0])
        assert np.mean(measured) == pytest.approx(predicted, abs=1.5), fill


def test_predicted_snr_follows_the_isp_the_jpeg_went_through():
    """The same blob developed by the lumia1020 ISP (white balance, 14.75× digital gain, toe and
    shoulder; planar raw, no JPEG): the predicted SNR with ``isp`` is the mean of the detector's
    SNR over noise draws within 1.5 dB, below the ISP's clipping and in it (the bright phases
    clip, the dark bands stay), where the sensor's own γ 2.2 output would predict otherwise."""
    from dataclasses import replace
    from types import SimpleNamespace

    from vlcsim.detect.background import detrend, profile, to_gray
    from vlcsim.detect.spectrum import analyze
    from vlcsim.isp import develop, get_isp
    from vlcsim.render.binning import binned_means, sub_rows
    from vlcsim.render.frames import Basis, compose
    from vlcsim.sensor import NoiseSwitches, apply_sensor
    from vlcsim.sensor.radiometry import photons_per_radiance
    from vlcsim.waveforms import Square

    camera = replace(get_preset("generic640").scaled(160), prnu=0.0, dsnu_e=0.0, column_fpn_e=0.0,
                     vignetting_corner=1.0)
    exposure, iso = 2e-4, 800.0
    timing = camera.rolling_shutter(exposure_s=exposure)
    mask = np.zeros((camera.height, camera.width), bool)
    mask[30:90, 60:100] = True
    per_radiance = (photons_per_radiance(camera, exposure) * np.asarray(camera.quantum_efficiency)).mean()
    tone = Square(700.0, duty=0.5)
    isp = get_isp("lumia1020")
    for fill in (0.05, 0.3):
        led = np.zeros((camera.height, camera.width, 3), np.float32)
        led[mask] = fill * camera.saturation_capacity_e(iso) / per_radiance
        basis = Basis(leds={"T": led}, ambient=np.zeros_like(led), metadata={})
        args = (SimpleNamespace(led_id="T"), basis, {"T": tone}, mask)
        predicted = pd.predicted_snr_db(*args, camera=camera, timing=timing, iso=iso, isp=isp)
        plain = pd.predicted_snr_db(*args, camera=camera, timing=timing, iso=iso)
        radiance = compose(basis, {"T": binned_means(tone, timing, sub_rows(camera))})
        measured = []
        for seed in range(12):
            raw = apply_sensor(radiance, camera=camera, exposure_s=exposure, iso=iso, seed=seed,
                               noise=NoiseSwitches(prnu=False, dsnu=False, column=False),
                               falloff=False, output="raw", bayer=False)
            image = develop(raw.raw_dn, settings=isp, black_level_dn=raw.black_level_dn,
                            white_level_dn=raw.white_level_dn, dither_seed=seed)
            x = profile(to_gray(image) / 255, mask=mask)
            measured.append(analyze(detrend(x), row_time_s=camera.row_time_s,
                                    candidates_hz=[700.0]).snr_db[0])
        assert np.mean(measured) == pytest.approx(predicted, abs=1.5), fill
        assert abs(plain - np.mean(measured)) > 3.0, fill   # the ISP is what the label follows


def test_auto_exposure_meters_the_developed_picture():
    """Through an ISP with digital gain g the brightest pixels reach the fill after the gain:
    the exposure is 1/g of the sensor output's."""
    from vlcsim.isp import get_isp

    camera = get_preset("generic640").scaled(64)
    radiance = np.full((camera.height, camera.width, 3), 0.01, np.float32)
    radiance[:4, :4] = 5.0
    isp = get_isp("lumia1020")
    plain = pd.auto_exposure(radiance, camera, iso=100, low_s=1e-9, high_s=1.0)
    assert pd.auto_exposure(radiance, camera, iso=100, low_s=1e-9, high_s=1.0, isp=isp) \
        == pytest.approx(plain / isp.exposure_gain, rel=1e-12)


@pytest.mark.slow
def test_dataset_command_writes_a_population_from_a_generator_config(tmp_path):
    import subprocess
    import sys

    import tomli_w

    from .conftest import tiny_raw

    raw = tiny_raw(rooms=1, views_per_room=1, images_per_view=1)
    config = tmp_path / "pop.toml"
    config.write_text(tomli_w.dumps(raw))
    run = subprocess.run([sys.executable, "-m", "vlcsim.cli", "dataset", str(config), "--out",
                          str(tmp_path / "out"), "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    doc = json.loads(run.stdout)
    assert doc["format"] == "vlcsim-population" and doc["images"] == doc["rooms"] == 1
    check = subprocess.run([sys.executable, "-m", "vlcsim.cli", "dataset", "--validate",
                            str(tmp_path / "out"), "--json"], capture_output=True, text=True)
    assert check.returncode == 0 and json.loads(check.stdout)["ok"] is True
    raw["generator"]["rooms"] = -1
    config.write_text(tomli_w.dumps(raw))
    bad = subprocess.run([sys.executable, "-m", "vlcsim.cli", "dataset", str(config), "--out",
                          str(tmp_path / "bad")], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "generator.rooms" in bad.stderr
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_a_moving_view_labels_each_led_where_its_rows_saw_it(tiny_config):
    """A phone moving at 3 m/s and 90°/s: each LED's label is its centre at the pose of the
    moment its own rows were exposed, and the one-pass render of the moving camera (that LED
    alone, lit constantly: no bands, no neighbours) moves its image from where the still
    mid-frame camera sees it by as much."""
    from vlcsim.population.config import population_config_from_dict
    from vlcsim.population.dataset import _follow_motion, direct_radiance
    from vlcsim.population.rooms import draw_room, draw_views, load_room
    from vlcsim.render import render
    from vlcsim.sweep.geometry import project_leds
    from vlcsim.waveforms import Constant

    from .conftest import tiny_raw

    raw = tiny_raw(rooms=1, views_per_room=2, images_per_view=1, spp=4)
    # no textured surfaces: the renders below keep the ambient light on, and a bright surface
    # would pass the LED's 10% threshold
    raw["generator"]["surfaces"] = {"count": 0}
    raw["generator"]["camera"] |= {"motion_share": 1.0, "speed_m_per_s": 3.0,
                                   "spin_deg_per_s": 90.0, "aim": "up", "tilt_deg": 0.0,
                                   "height_m": 0.3, "width_px": 320}
    config = population_config_from_dict(raw)
    room = draw_room(config, 0)
    checked = 0
    for view in draw_views(config, room):
        assert view.moving and np.allclose(view.pose_at(0.3, 0.3), view.world_from_camera)
        scene = load_room(room, view, spp=4, max_depth=1)
        camera = scene.camera
        timing = camera.rolling_shutter(exposure_s=1e-4, t0_s=0.0)
        t_mid = timing.frame_period_s / 2
        pose = np.asarray(view.world_from_camera)
        projected = project_leds(scene.leds, pose, camera)
        _, moved = _follow_motion(scene.leds, view, np.zeros((camera.height, camera.width),
                                                             np.uint8), projected,
                                  camera=camera, timing=timing)
        for led in scene.leds:
            static = projected[led.led_id][0]
            centre, blur = moved[led.led_id]
            if led.led_id.startswith("F") or not all(5 <= c < lim - 5 for c, lim in zip(
                    (*static, *centre), (camera.width, camera.height) * 2, strict=True)):
                continue
            alone = {other.led_id: Constant(float(other.led_id == led.led_id)) for other in scene.leds}
            level = direct_radiance(led, pose[:3, 3])[0]
            shown = []
            for kw in ({"camera_pose": lambda t, v=view, m=t_mid: v.pose_at(t, m),
                        "pose_samples": 4}, {}):
                image = render(scene, exposure_s=1e-4, waveforms=alone, seed=1, **kw).radiance
                ys, xs = np.nonzero(image.mean(-1) >= 0.1 * level)
                if xs.size and (xs.min() == 0 or ys.min() == 0 or xs.max() == camera.width - 1
                                or ys.max() == camera.height - 1):
                    break            # the frame cuts it: its centroid is not its centre's
                shown.append(np.array([xs.mean(), ys.mean()]) if xs.size else None)
            if len(shown) < 2 or shown[0] is None or shown[1] is None:
                continue
            # the image moved as the label did (the threshold's own bias cancels; 4 spp edges: ±0.2 px)
            moved_by, predicted_by = shown[0] - shown[1], np.asarray(centre) - static
            assert np.hypot(*(moved_by - predicted_by)) <= 0.5 + blur / 4, (led.led_id, moved_by,
                                                                           predicted_by)
            checked += np.hypot(*predicted_by) > 2.0     # the motion moved it measurably
    assert checked >= 2


@pytest.mark.slow
def test_rooms_of_the_same_structure_reuse_their_kernels(tmp_path):
    """Rooms that differ in sizes, positions, levels and materials but not in their counts of
    shapes and emitters by kind (panels, a window and a textured surface included: rectangle
    emitters are meshes, a surface's bitmap has a fixed size) launch no kernel that the first
    room did not compile, in any view."""
    from vlcsim.population.config import population_config_from_dict
    from vlcsim.population.rooms import draw_room

    config = population_config_from_dict({"generator": {
        "rooms": 3, "views_per_room": 2, "images_per_view": 1, "spp": 1, "max_depth": 2,
        "kinds": {"choice": ["office"], "office": {
            "length_m": [5.0, 6.0], "width_m": 5.0, "ceiling_m": [2.6, 3.0], "boxes": 1,
            "openings": 1, "opening": "window", "layout": "grid", "spacing_m": 2.5,
            "type": "panel", "floor": "diffuse"}},
        "tags": {"channels": 1, "waveform": "square", "f_min_hz": 500.0},
        "foreign": {"count": 1, "kind": "fluorescent"}, "surfaces": {"count": 1},
        "camera": {"preset": "generic640", "width_px": 160, "png_share": 1.0,
                   "auto_exposure": 0.0}}})
    rooms = [draw_room(config, i) for i in range(3)]
    assert len({r.structure for r in rooms}) == 1
    assert len({(r.length_m, r.ceiling_m) for r in rooms}) == 3
    costs = [pd.write_room(tmp_path, config, room, 10 * room.index, "test") for room in rooms]
    assert costs[0]["kernel_launches"] > 0
    for cost in costs[1:]:
        assert cost["kernel_cache_misses"] == 0 and cost["view_kernel_cache_misses"] == [0, 0]
