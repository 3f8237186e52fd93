"""Labelled synthetic datasets for benchmarking LED detectors (format ``vlcsim-dataset`` v1).

``write_dataset(config, out)`` renders one basis per camera pose and composes several camera
images per pose with random exposure, ISO, frame start and LED phases (all drawn up front from
``numpy.random.default_rng(seed)``, so the same config and seed give identical bytes)::

    DIR/manifest.json          format, version, config, provenance, images, splits
    DIR/images/000000.png      camera image (sensor output, 8-bit gamma-encoded RGB)
    DIR/exr/000000.exr         optional: the linear radiance (float32 OpenEXR)
    DIR/masks/000000.png       uint8 label map: 0 background, i + 1 where LED i is seen directly
    DIR/labels/000000.json     per-image labels (below)

Labels: ``leds`` (per LED: ``led_id``, ``mask_value``, ``waveform``, ``frequency_hz``,
``phase_rad``, ``duty``, ``centre_m``, projected ``centroid_px`` (x, y), ``bbox_px`` of the mask
(x0, y0, x1, y1, end exclusive; null when not seen), ``area_px``, ``visible``), the camera
(``camera``, ``width``, ``height``, ``camera_matrix``, ``world_from_camera`` (OpenCV frame)),
``exposure_s``, ``iso``, ``row_time_s``, ``t0_s``, ``seed`` (sensor noise), ``render_seed``,
``spp``, ``scene``, and the SHA-256 of every file of the image. Splits are fixed per pose (no
pose is in two splits). Files are written atomically, labels last: an image is complete when its
labels exist and the hashes match, so a rerun of the same config fills the gaps and leaves the
rest untouched.

The folder is a :class:`vlcsim.folders.OutputFolder`: locked while a run writes it (a second run
is refused), its files recorded before the first one is written; a folder holding another
config's dataset is refused unless ``overwrite`` (which first removes exactly the recorded files
of that run), and a folder holding a file vlcsim did not write is refused, naming it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import numpy as np

from vlcsim.errors import ParameterError
from vlcsim.folders import (
    OutputFolder,
    Record,
    Series,
    config_key,
    inside,
    package_version,
    unexpected_files,
)
from vlcsim.folders import provenance as folder_provenance
from vlcsim.render.limits import MAX_SPP
from vlcsim.sweep.config import (
    check_iso_values,
    config_from_dict,
    known_keys,
    read_config,
    sweep_camera,
)
from vlcsim.sweep.geometry import project_leds
from vlcsim.sweep.parameters import PARAMETERS, strict_bool, strict_int
from vlcsim.sweep.pipeline import compose_point, render_params

FORMAT = "vlcsim-dataset"
VERSION = 1
DATASET_KEYS = {"name", "scene", "camera", "width", "height", "spp", "seed", "poses",
                "images_per_pose", "exr", "splits", "random_phase", "max_depth"}
RANDOM_KEYS = {"exposure_s", "iso", "t0_s", "ambient_scale", "camera_dx_m", "camera_dy_m",
               "camera_dz_m"}
MASK_FRACTION = 0.5  # a pixel sees an LED directly where its basis image is ≥ half its peak
#: Most images a dataset may hold (each is 3–4 files and a planned entry in memory).
MAX_IMAGES = 1_000_000


@dataclass(frozen=True)
class DatasetConfig:
    """A validated dataset config (see the module docstring and ``docs/sweep.md``)."""

    raw: dict
    name: str
    sweep: object            # SweepConfig carrying scene/camera/seed for the render stage
    spp: int
    seed: int
    poses: int
    images_per_pose: int
    exr: bool
    splits: dict
    random_phase: bool
    randomize: dict

    @property
    def size(self) -> int:
        return self.poses * self.images_per_pose


def load_dataset_config(path) -> DatasetConfig:
    """Read and validate a dataset TOML file."""
    return dataset_config_from_dict(read_config(path))


def dataset_config_from_dict(raw: dict) -> DatasetConfig:
    """Validate a dataset config given as nested dicts."""
    known_keys("config", raw, {"dataset", "randomize"})
    ds = raw.get("dataset")
    if not isinstance(ds, dict):
        raise ParameterError("dataset", ds, "a [dataset] table with at least 'scene'")
    known_keys("dataset", ds, DATASET_KEYS)
    rnd = raw.get("randomize", {})
    if not isinstance(rnd, dict):
        raise ParameterError("randomize", rnd, "a [randomize] table")
    known_keys("randomize", rnd, RANDOM_KEYS)
    randomize = {}
    for k, v in rnd.items():
        p = PARAMETERS[k]
        if isinstance(v, list):
            if len(v) != 2:
                raise ParameterError(f"randomize.{k}", v, f"[low, high] in {p.unit}")
            lo, hi = (p.check(f"randomize.{k}", x) for x in v)
            if not hi >= lo:
                raise ParameterError(f"randomize.{k}", v, "[low, high] with low <= high")
            randomize[k] = (lo, hi)
        else:
            x = p.check(f"randomize.{k}", v)
            randomize[k] = (x, x)
    spp = strict_int("dataset.spp", ds.get("spp", 8), 1, MAX_SPP)
    seed = strict_int("dataset.seed", ds.get("seed", 0), 0, 2**31 - 1)
    poses = strict_int("dataset.poses", ds.get("poses", 1), 1, MAX_IMAGES)
    per_pose = strict_int("dataset.images_per_pose", ds.get("images_per_pose", 1), 1, MAX_IMAGES)
    if poses * per_pose > MAX_IMAGES:
        raise ParameterError("dataset.images_per_pose", per_pose, f"at most {MAX_IMAGES} images "
                             f"in all (poses × images_per_pose = {poses * per_pose})")
    name = ds.get("name", "dataset")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ParameterError("dataset.name", name, "a non-empty name without '/' or a leading '.'")
    for k in ("width", "height"):
        if k in ds:
            strict_int(f"dataset.{k}", ds[k], 8, 20000)
    # The sweep validator checks scene, camera, size and the extreme exposures' timing.
    axes = {k: sorted(set(randomize[k])) for k in ("exposure_s",) if k in randomize}
    sweep = config_from_dict({
        "sweep": {k: ds[k] for k in ("scene", "camera", "width", "height", "max_depth") if k in ds}
        | {"seed": seed, "metrics": ["detected"]},
        "fixed": {"spp": spp}, "axes": axes})
    if "iso" in randomize:
        check_iso_values(sweep_camera(sweep), randomize["iso"], "randomize.iso")
    splits = ds.get("splits", {"train": 0.7, "val": 0.15, "test": 0.15})
    if not isinstance(splits, dict) or not splits or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0 for v in splits.values()) \
            or not abs(sum(splits.values()) - 1) < 1e-9:
        raise ParameterError("dataset.splits", splits, "a table of fractions >= 0 summing to 1")
    return DatasetConfig(
        raw=raw, name=name, sweep=sweep, spp=spp, seed=seed, poses=poses,
        images_per_pose=per_pose, exr=strict_bool("dataset.exr", ds.get("exr", False)),
        splits=dict(splits),
        random_phase=strict_bool("dataset.random_phase", ds.get("random_phase", True)),
        randomize=randomize)


def plan_images(config: DatasetConfig) -> list[dict]:
    """Every image's parameters, drawn up front from ``default_rng(seed)`` in a fixed order."""
    from vlcsim.scene import parse_leds

    rng = np.random.default_rng(config.seed)
    leds = parse_leds(config.sweep.scene)
    split_of = assign_splits(config.splits, config.poses, rng)

    def draw(name, default=None):
        if name not in config.randomize:
            return default
        lo, hi = config.randomize[name]
        return float(rng.uniform(lo, hi)) if hi > lo else lo

    images = []
    for pose in range(config.poses):
        pose_params = {k: draw(k, 0.0) for k in ("camera_dx_m", "camera_dy_m", "camera_dz_m")}
        for _ in range(config.images_per_pose):
            point = {"spp": config.spp, "render_seed": config.seed + pose, **pose_params,
                     "exposure_s": draw("exposure_s"), "iso": draw("iso"), "t0_s": draw("t0_s", 0.0),
                     "ambient_scale": draw("ambient_scale", 1.0)}
            phases = {led.led_id: float(rng.uniform(0, 2 * np.pi)) if config.random_phase
                      else getattr(led.waveform, "phase_rad", 0.0) for led in leds}
            images.append({"id": f"{len(images):06d}", "pose": pose, "split": split_of[pose],
                           "point": point, "phases": phases,
                           "seed": int(rng.integers(0, 2**31 - 1))})
    return images


def assign_splits(splits: dict, count: int, rng: np.random.Generator) -> list[str]:
    """The split of each of ``count`` groups (poses, rooms): a random order from ``rng`` cut at
    the cumulative ``splits`` fractions, so no group is in two splits."""
    names = list(splits)
    cuts = np.round(np.cumsum([splits[n] for n in names]) * count).astype(int)
    out = [""] * count
    for rank, group in enumerate(rng.permutation(count)):
        out[int(group)] = names[int(np.searchsorted(cuts, rank, side="right"))]
    return out


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _write_json(path, obj) -> None:
    from vlcsim.io import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")


def _complete(out: Path, image: dict) -> bool:
    labels = out / "labels" / f"{image['id']}.json"
    if not labels.is_file():
        return False
    try:
        lab = json.loads(labels.read_text())
        return all(inside(out, lab[k]).is_file() and _sha256(inside(out, lab[k]))
                   == lab[k + "_sha256"] for k in ("image", "mask", "exr") if lab.get(k))
    except (OSError, ValueError, KeyError, TypeError):  # (ParameterError is a ValueError)
        return False


def dataset_record(config: DatasetConfig) -> Record:
    """Every file a dataset of ``config`` may hold (its folder's record)."""
    parts = [("images", "png"), ("masks", "png"), ("labels", "json")] + \
        ([("exr", "exr")] if config.exr else [])
    return Record(kind=FORMAT, key=config_key(config.raw), files=frozenset({"manifest.json"}),
                  series=tuple(Series(f"{d}/{{}}.{ext}", (config.size,), width=6)
                               for d, ext in parts))


def write_dataset(config: DatasetConfig, out, *, progress: bool = False, workers: int | None = 0,
                  scheduler=None, render_workers: bool | None = None,
                  overwrite: bool = False) -> dict:
    """Write (or complete) the dataset in ``out``; returns the manifest.

    ``out`` is locked while the run writes it. A folder holding a dataset of the same config is
    completed (a rerun fills the gaps); one holding any other vlcsim output is refused unless
    ``overwrite``, which first removes exactly that run's recorded files; a folder holding a
    file vlcsim did not write is refused (one-line :class:`ParameterError` naming it).

    Runs on the sweep engine (:func:`vlcsim.sweep.run_groups`): one render group per pose, its
    images written by tasks in worker processes (``workers``, default 0: this process; ``None``:
    one per core) or on a Dask cluster (``scheduler``); the poses render in the workers when
    there are many (``render_workers``, as :func:`vlcsim.sweep.run_sweep`). Every image's
    parameters are drawn up front, so the bytes do not depend on where or in what order it ran.
    """
    out = Path(out)
    with OutputFolder(out, FORMAT, overwrite=overwrite,
                      resume_key=config_key(config.raw)) as folder:
        folder.start(dataset_record(config))
        return _write_dataset(config, out, progress=progress, workers=workers,
                              scheduler=scheduler, render_workers=render_workers)


def _write_dataset(config: DatasetConfig, out: Path, *, progress, workers, scheduler,
                   render_workers) -> dict:
    from tqdm import tqdm

    from vlcsim.sweep import auto_render_workers, run_groups
    from vlcsim.sweep.executors import make_executor

    manifest_path = out / "manifest.json"
    images = plan_images(config)
    todo = [im for im in images if not _complete(out, im)]
    by_pose: dict = {}
    for im in todo:
        by_pose.setdefault(im["pose"], []).append(im)
    groups = ((render_params(config.sweep, ims[0]["point"]), len(ims), iter(ims))
              for ims in by_pose.values())
    if render_workers is None:
        render_workers = auto_render_workers(len(by_pose), workers)
    variants = set()
    with tqdm(total=len(images), initial=len(images) - len(todo), unit="image",
              desc=config.name, disable=not progress) as bar:
        executor = make_executor(scheduler=scheduler, workers=workers,
                                 render_workers=render_workers)
        try:
            def finished(result):
                variants.update(result)
                bar.update(len(result))

            run_groups(executor, config.sweep, groups,
                       lambda handle, chunk: (write_images, (out, config, handle, chunk)), finished)
        finally:
            executor.close()
    manifest = {
        "format": FORMAT, "version": VERSION, "name": config.name, "config": config.raw,
        "seed": config.seed, "provenance": _provenance(min(variants) if variants else None),
        "images": [{"id": im["id"], "split": im["split"], "pose": im["pose"],
                    "labels": f"labels/{im['id']}.json",
                    "labels_sha256": _sha256(out / "labels" / f"{im['id']}.json")}
                   for im in images],
        "splits": {name: [im["id"] for im in images if im["split"] == name]
                   for name in config.splits},
    }
    _write_json(manifest_path, manifest)
    return manifest


def write_images(out: Path, config: DatasetConfig, handle, images: list) -> list:
    """Worker task: write ``images`` of one pose (its basis behind ``handle``); returns the
    render variant once per image."""
    from vlcsim.sweep.executors import resolve_shared

    setup = resolve_shared(handle)
    for im in images:
        _write_image(out, config, setup, im)
    return [setup.variant] * len(images)


def _provenance(variant) -> dict:
    """vlcsim's version and git revision (:func:`vlcsim.folders.provenance`), Mitsuba's
    version and the render variant."""
    from vlcsim.variant import choose_variant

    return {**folder_provenance(), "mitsuba_version": package_version("mitsuba"),
            "variant": variant or choose_variant()}


def _write_image(out: Path, config: DatasetConfig, setup, im: dict):
    import dataclasses

    from vlcsim.io import write_exr, write_png
    from vlcsim.sensor import apply_sensor

    basis = setup.basis
    leds = tuple(dataclasses.replace(led, waveform=dataclasses.replace(
        led.waveform, phase_rad=im["phases"][led.led_id]))
        if hasattr(led.waveform, "phase_rad") else led for led in setup.leds)
    setup = dataclasses.replace(setup, leds=leds)
    camera, timing, waveforms, radiance = compose_point(config.sweep, setup, im["point"])
    sensor = apply_sensor(radiance, camera=camera, exposure_s=timing.exposure_s,
                          iso=im["point"]["iso"], seed=im["seed"])
    projected = project_leds(leds, setup.world_from_camera, camera)
    mask = np.zeros(radiance.shape[:2], np.uint8)
    labels_leds = []
    for n, led in enumerate(leds):
        centre, _, front = projected[led.led_id]
        lum = basis.leds[led.led_id].mean(axis=-1)
        inside = front and 0 <= centre[0] < camera.width and 0 <= centre[1] < camera.height
        seen = (lum >= MASK_FRACTION * lum.max()) & inside if lum.max() > 0 else lum > 1
        mask[seen & (mask == 0)] = n + 1
        ys, xs = np.nonzero(seen)
        w = waveforms[led.led_id]
        labels_leds.append({
            "led_id": led.led_id, "mask_value": n + 1, "waveform": w.to_dict(),
            "frequency_hz": getattr(w, "frequency_hz", None),
            "phase_rad": getattr(w, "phase_rad", None), "duty": getattr(w, "duty", None),
            "centre_m": led.centre_m.tolist(), "centroid_px": centre.tolist() if front else None,
            "bbox_px": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1]
            if xs.size else None,
            "area_px": int(xs.size), "visible": bool(xs.size)})
    i = im["id"]
    files = {"image": f"images/{i}.png", "mask": f"masks/{i}.png"}
    write_png(out / files["image"], sensor.image)
    write_png(out / files["mask"], mask)
    if config.exr:
        files["exr"] = f"exr/{i}.exr"
        write_exr(out / files["exr"], radiance, {"id": i, "radiance_unit": "W sr^-1 m^-2"})
    labels = {
        "format": FORMAT + "-labels", "version": VERSION, "id": i, "split": im["split"],
        "pose": im["pose"], **files, **{k + "_sha256": _sha256(out / v) for k, v in files.items()},
        "scene": config.sweep.scene, "camera": camera.name, "width": camera.width,
        "height": camera.height, "camera_matrix": camera.camera_matrix.tolist(),
        "world_from_camera": setup.world_from_camera.tolist(), "exposure_s": timing.exposure_s,
        "iso": sensor.iso, "row_time_s": timing.row_time_s, "t0_s": timing.t0_s,
        "seed": im["seed"], "render_seed": im["point"]["render_seed"], "spp": config.spp,
        "leds": labels_leds,
    }
    _write_json(out / "labels" / f"{i}.json", labels)


def read_manifest(folder: Path, fmt: str, version: int) -> tuple[dict | None, list[str]]:
    """``(manifest, [])`` from ``folder/manifest.json``, or ``(None, [problem])`` when it is
    unreadable or not a ``fmt`` manifest of ``version`` (shared by datasets and videos)."""
    try:
        manifest = json.loads((Path(folder) / "manifest.json").read_text())
    except (OSError, ValueError) as err:
        return None, [f"manifest.json: unreadable ({err})"]
    if not isinstance(manifest, dict) or manifest.get("format") != fmt \
            or manifest.get("version") != version:
        return None, [f"manifest.json: not a {fmt} v{version} manifest"]
    return manifest, []


def validate(path) -> list[str]:
    """Problems found in a dataset folder (empty list: intact). Checks the manifest, every
    file's presence and SHA-256, that images decode at their labelled size, the splits, that
    every path stays inside the folder (no ``..``, no absolute path, no symlink out of it: such
    a path is a problem and is never read) and that the folder holds no file the manifest does
    not list (a stale image of an earlier run). A manifest or label file with a missing key or a
    value of the wrong type is a problem, not a crash."""
    out = Path(path)
    manifest, problems = read_manifest(out, FORMAT, VERSION)
    if problems:
        return problems
    entries, splits = manifest.get("images"), manifest.get("splits")
    if not isinstance(entries, list) or not isinstance(splits, dict) \
            or not all(isinstance(m, list) for m in splits.values()):
        return ["manifest.json: malformed ('images' must be a list, 'splits' a table of lists)"]
    problems = []
    try:
        ids = [im["id"] for im in entries]
        in_splits = [i for members in splits.values() for i in members]
        if sorted(map(str, in_splits)) != sorted(map(str, ids)):
            problems.append("manifest.json: splits do not list every image exactly once")
    except (KeyError, TypeError) as err:
        return [f"manifest.json: malformed image entry ({type(err).__name__}: {err})"]
    expected = {"manifest.json"}
    problems += validate_entries(out, entries, expected, files=("image", "mask", "exr"),
                                 damaged=("images/{}.png", "masks/{}.png", "exr/{}.exr"))
    return problems + unexpected_files(out, expected)


def validate_entries(out: Path, entries, expected: set, *, files: tuple, damaged: tuple) -> list:
    """Problems of a manifest's image entries: each entry's labels file (inside ``out``, its
    checksum) and the ``files`` its labels name (:func:`check_labelled_files`). Every file
    checked is added to ``expected``, and so are the ``damaged`` names (formatted with the
    image id) of an entry with a problem: reported, not also listed as stale."""
    problems = []
    for n, entry in enumerate(entries):
        try:
            found = _validate_entry(out, entry, expected, files)
        except (KeyError, TypeError, AttributeError, ValueError) as err:
            found = [f"manifest.json: image entry {n} malformed ({type(err).__name__}: {err})"]
        problems += found
        if found and isinstance(entry, dict):
            expected.update(name.format(entry.get("id")) for name in damaged)
    return problems


def _validate_entry(out: Path, entry: dict, expected: set, files: tuple) -> list[str]:
    try:
        lab_path = inside(out, entry["labels"], what="labels")
    except ParameterError as err:
        return [f"manifest.json: image {entry['id']}: {err}"]
    expected.add(PurePosixPath(entry["labels"]).as_posix())
    if not lab_path.is_file():
        return [f"{entry['labels']}: missing"]
    if _sha256(lab_path) != entry["labels_sha256"]:
        return [f"{entry['labels']}: checksum mismatch (corrupted or modified)"]
    lab = json.loads(lab_path.read_text())
    return check_labelled_files(out, lab, files, images=("image", "mask"),
                                size=(lab["width"], lab["height"]), source=entry["labels"],
                                expected=expected)


def check_labelled_files(out: Path, lab: dict, keys, *, images, size: tuple,
                         source: str = "labels", expected: set | None = None) -> list[str]:
    """Problems of the files a label names under ``keys`` (each with its ``<key>_sha256``):
    a path out of the folder (never read), missing, checksum mismatch, and for the ``images``
    unreadable or not ``size`` (width, height) pixels. The paths named go to ``expected``.
    Shared by datasets, populations and videos."""
    from vlcsim.io import read_image

    if not isinstance(lab, dict):
        return [f"{source}: malformed (not a JSON object)"]
    problems = []
    for k in keys:
        if not lab.get(k):
            continue
        try:
            f = inside(out, lab[k], what=k)
        except ParameterError as err:
            problems.append(f"{source}: {err}")
            continue
        if expected is not None:
            expected.add(PurePosixPath(lab[k]).as_posix())
        if not f.is_file():
            problems.append(f"{lab[k]}: missing")
        elif _sha256(f) != lab.get(k + "_sha256"):
            problems.append(f"{lab[k]}: checksum mismatch (corrupted or truncated)")
        elif k in images:
            try:
                shape = read_image(f).shape[:2]
            except (ParameterError, OSError) as err:
                problems.append(f"{lab[k]}: unreadable ({err})")
                continue
            if shape != (size[1], size[0]):
                problems.append(f"{lab[k]}: size {shape[::-1]} != {size[0]}x{size[1]}")
    return problems


@dataclass(frozen=True)
class Sample:
    """One dataset image: id, split, labels dict; ``image``/``mask`` load on access."""

    root: Path
    id: str
    split: str
    labels: dict

    @property
    def image(self) -> np.ndarray:
        from vlcsim.io import read_image

        return read_image(inside(self.root, self.labels["image"], what="image"))

    @property
    def mask(self) -> np.ndarray:
        from vlcsim.io import read_image

        return read_image(inside(self.root, self.labels["mask"], what="mask"))

    @property
    def radiance(self) -> np.ndarray | None:
        from vlcsim.io import read_exr

        return read_exr(inside(self.root, self.labels["exr"], what="exr"))[0] \
            if self.labels.get("exr") else None


def load(path, *, split: str | None = None, check: bool = True) -> list[Sample]:
    """The samples of a dataset (optionally one split); ``check`` validates it first."""
    out = Path(path)
    if check:
        problems = validate(out)
        if problems:
            raise ParameterError("dataset", str(out), f"an intact dataset ({len(problems)} "
                                 f"problem(s), first: {problems[0]})")
    manifest = json.loads((out / "manifest.json").read_text())
    if split is not None and split not in manifest["splits"]:
        raise ParameterError("split", split, "one of " + ", ".join(manifest["splits"]))
    return [Sample(root=out, id=e["id"], split=e["split"],
                   labels=json.loads(inside(out, e["labels"], what="labels").read_text()))
            for e in manifest["images"] if split is None or e["split"] == split]
