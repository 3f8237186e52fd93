"""Scenes: bundled Mitsuba XML files with modulated LEDs, their LED list, and loading.

An LED is an emissive shape (``rectangle`` or ``disk``) with an ``id`` whose area emitter's radiance
is a ``vlc_led`` texture declaring ``led_id`` and its waveform (see :mod:`vlcsim.plugins`). Scene
files take the parameters ``$width $height $spp $fx $fy $cx $cy $max_depth`` (XML ``<default>``s),
which :func:`load_scene` fills from a camera preset.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError
from vlcsim.waveforms import Waveform, waveform_from_dict

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
_LIST_KEYS = {"bits", "symbols", "frequencies_hz"}


def bundled_scenes() -> dict[str, Path]:
    """Name → path of the scenes shipped in ``scenes/``."""
    return {p.stem: p for p in sorted(SCENES_DIR.glob("*.xml"))}


def scene_path(scene) -> Path:
    """Resolve a bundled scene name or an XML path (clear error if neither)."""
    scenes = bundled_scenes()
    if str(scene) in scenes:
        return scenes[str(scene)]
    path = Path(scene)
    if path.suffix == ".xml" and path.is_file():
        return path
    raise ParameterError("scene", str(scene), "a bundled scene (" + ", ".join(scenes)
                         + ") or an existing .xml file")


def waveform_spec_from_properties(props: dict) -> dict:
    """Waveform dict from scene properties (lists given as strings such as ``"1011"``/``"1,2"``)."""
    spec = {"kind": props.get("waveform", "square")}
    for name, value in props.items():
        if name == "waveform":
            continue
        if name in _LIST_KEYS and isinstance(value, str):
            items = list(value) if name == "bits" and "," not in value else value.split(",")
            value = [float(v) if name == "frequencies_hz" else int(v) for v in items if v.strip()]
        spec[name] = value
    waveform_from_dict(spec)  # validate now, with the parameter's name in the error
    return spec


@dataclass(frozen=True)
class LedInfo:
    """One LED of a scene: id, geometry (world metres) and waveform."""

    led_id: str
    shape_id: str
    waveform: Waveform
    centre_m: np.ndarray | None = None
    normal: np.ndarray | None = None
    size_m: np.ndarray | None = None
    area_m2: float | None = None

    def to_dict(self) -> dict:
        d = {"id": self.led_id, "shape_id": self.shape_id, "waveform": self.waveform.to_dict()}
        if self.centre_m is not None:
            d.update(centre_m=self.centre_m.tolist(), normal=self.normal.tolist(),
                     size_m=self.size_m.tolist(), area_m2=self.area_m2)
        return d


def _xml_value(el):
    v = el.get("value")
    return {"float": float, "integer": int, "boolean": lambda s: s.lower() == "true"}.get(
        el.tag, str)(v)


def parse_leds(path) -> list[LedInfo]:
    """LEDs declared in a scene XML (ids and waveforms; no geometry, no Mitsuba needed)."""
    path = scene_path(path)
    root = ET.parse(path).getroot()
    leds = []
    for shape in root.iter("shape"):
        for tex in shape.iter("texture"):
            if tex.get("type") != "vlc_led":
                continue
            props = {el.get("name"): _xml_value(el) for el in tex
                     if el.tag in ("float", "integer", "string", "boolean")}
            led_id = str(props.pop("led_id", shape.get("id")))
            spec = waveform_spec_from_properties(props)
            leds.append(LedInfo(led_id=led_id, shape_id=shape.get("id") or led_id,
                                waveform=waveform_from_dict(spec)))
    ids = [led.led_id for led in leds]
    if len(set(ids)) != len(ids):
        raise ParameterError("led_id", ids, f"distinct LED ids in {path}")
    return leds


@dataclass
class Scene:
    """A loaded scene: Mitsuba scene, its LEDs (with geometry), plugin handles and camera."""

    name: str
    path: Path
    camera: CameraPreset
    spp: int
    mi_scene: object
    leds: list[LedInfo]
    textures: dict = field(repr=False)
    sensor: object = field(repr=False)
    cache: dict = field(default_factory=dict, repr=False)  # per-scene renderer state (kernels)

    @property
    def world_from_camera(self) -> np.ndarray:
        """The scene camera's pose (4×4, OpenCV camera convention, metres)."""
        return self.sensor.world_from_camera.copy()


def load_scene(scene, *, camera: CameraPreset, spp: int = 16, max_depth: int = 4,
               params: dict | None = None, spectral=None) -> Scene:
    """Load a bundled scene or XML file for ``camera`` (size and intrinsics) at ``spp``.

    ``params`` sets other scene parameters (e.g. ``{"ambient": 0.05}``, W·sr⁻¹·m⁻²). An
    ``ambient`` emitter whose radiance is 0 is left out: Mitsuba picks emitters uniformly for
    next-event estimation, so a dark one would waste samples, and spectral variants refuse it.
    ``spectral`` (a :class:`vlcsim.spectral.SpectralCamera`, spectral variants only) gives the
    LEDs their SPD and the film the camera's channel sensitivities: the frame is raw camera RGB.
    """
    from vlcsim.plugins import created_instances
    from vlcsim.textures import ensure_textures
    from vlcsim.variant import mitsuba

    path = scene_path(scene)
    leds = parse_leds(path)
    mi = mitsuba()
    ensure_textures()
    root = ET.parse(path).getroot()
    defaults = {el.get("name"): el.get("value") for el in root.iter("default")}
    unknown = set(params or {}) - set(defaults)
    if unknown:
        raise ParameterError("params", sorted(unknown), "parameters the scene declares: "
                             + ", ".join(sorted(defaults)))
    values = {"width": camera.width, "height": camera.height, "spp": int(spp), "fx": camera.fx_px,
              "fy": camera.fy_px, "cx": camera.cx_px, "cy": camera.cy_px,
              "max_depth": int(max_depth), **(params or {})}
    values = {k: v for k, v in values.items() if k in defaults}
    if float(values.get("ambient", defaults.get("ambient", 1.0))) == 0.0:
        for el in [e for e in root if e.tag == "emitter" and e.get("id") == "ambient"]:
            root.remove(el)
    if spectral is not None:
        if not mi.is_spectral:
            raise ParameterError("spectral", mi.variant(), "a spectral variant (set "
                                 "VLCSIM_VARIANT=llvm_ad_spectral or cuda_ad_spectral)")
        _make_spectral(root, spectral)
    created_instances()
    resolver = mi.file_resolver()
    saved = [resolver[i] for i in range(len(resolver))]
    resolver.prepend(str(path.parent))  # relative texture paths, as load_file would resolve them
    try:
        # optimize=False: Mitsuba's shape merging orders shapes (hence emitter sampling and every
        # random draw) differently from one process to the next; without it renders are
        # reproducible byte for byte.
        mi_scene = mi.load_string(ET.tostring(root, encoding="unicode"), optimize=False,
                                  **values)
    finally:
        resolver.clear()
        for entry in saved:
            resolver.append(entry)
    instances = created_instances()
    by_id = {t.led_id: t for t in instances if hasattr(t, "waveform_spec")}
    # The scene file's order, not the (parallel) creation order: compose sums in this order.
    textures = {led.led_id: by_id[led.led_id] for led in leds if led.led_id in by_id}
    sensors = [s for s in instances if hasattr(s, "pose_table")]
    if not sensors:
        raise ParameterError("scene", str(path), "a scene whose sensor is 'vlc_rolling_shutter'")
    shapes = {s.id(): s for s in mi_scene.shapes()}
    with_geometry = []
    for led in leds:
        shape = shapes[led.shape_id]
        ps = shape.sample_position(0.0, mi.Point2f(0.5, 0.5))
        bbox = shape.bbox()
        with_geometry.append(LedInfo(
            led_id=led.led_id, shape_id=led.shape_id, waveform=led.waveform,
            centre_m=np.array(ps.p, dtype=np.float64).ravel(),
            normal=np.array(ps.n, dtype=np.float64).ravel(),
            size_m=np.array(bbox.max, dtype=np.float64) - np.array(bbox.min, dtype=np.float64),
            area_m2=float(shape.surface_area()[0])))
    return Scene(name=path.stem, path=path, camera=camera, spp=int(spp), mi_scene=mi_scene,
                 leds=with_geometry, textures=textures, sensor=sensors[0])


def _make_spectral(root, spectral) -> None:
    """Give every ``vlc_led`` the SPD of ``spectral`` and the film its channel sensitivities."""
    from vlcsim.spectral import spectrum_string

    for tex in root.iter("texture"):
        if tex.get("type") != "vlc_led":
            continue
        for el in [e for e in tex if e.get("name") == "radiance"]:
            total = float(np.mean([float(v) for v in el.get("value").replace(",", " ").split()]))
            tex.remove(el)
            ET.SubElement(tex, "spectrum", name="radiance",
                          value=spectrum_string(spectral.led_spectrum(total)))
    for film in root.iter("film"):
        film.set("type", "specfilm")
        for el in [e for e in film if e.get("name") == "pixel_format"]:
            film.remove(el)
        for name, pairs in spectral.film_channels().items():
            ET.SubElement(film, "spectrum", name=name, value=spectrum_string(pairs))


def list_leds(scene) -> list[LedInfo]:
    """The LEDs of a scene with their geometry (id, centre, normal, size, area, waveform).

    Loads the scene at a tiny size (geometry does not depend on the camera); use
    :func:`parse_leds` for ids and waveforms only, without Mitsuba.
    """
    from vlcsim.camera import get_preset

    if isinstance(scene, Scene):
        return list(scene.leds)
    return load_scene(scene, camera=get_preset("generic640").scaled(16), spp=1).leds
