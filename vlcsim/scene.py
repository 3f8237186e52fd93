"""Scenes: bundled Mitsuba XML files with modulated LEDs, their validation, LED list and loading.

An LED is an emissive shape (``rectangle`` or ``disk``) with an ``id`` whose area emitter's radiance
is a ``vlc_led`` texture declaring ``led_id``, its declared radiance and its waveform (see
:mod:`vlcsim.plugins.textures.vlc_led`; the declared radiance is the level an image of the LED
reads per camera channel, in RGB and spectral variants alike). Scene files take the parameters
``$width $height $spp $fx $fy $cx $cy $max_depth`` (XML ``<default>``s), which :func:`load_scene`
fills from a camera preset.

Scene files are untrusted input: :func:`read_scene_xml` parses them with ``defusedxml`` (no DTD, no
entities), substitutes the parameters and checks them before Mitsuba sees them — values of the
declared type, LEDs with ids and non-negative radiance, files inside the scene's folder, no
``<include>``/``<path>``, one ``vlc_rolling_shutter`` sensor and a ``box`` reconstruction filter.
Every problem is a one-line :class:`~vlcsim.errors.ParameterError` naming the file.

The bundled scenes are package data (``vlcsim/data/scenes``, found with :mod:`importlib.resources`),
so they are there wherever vlcsim is installed. Their procedural textures are generated on first
use into ``textures/`` beside them or, where the package's folder is read-only, into the user's
cache (``$XDG_CACHE_HOME/vlcsim/scenes/textures``, default ``~/.cache``).
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import defusedxml
import defusedxml.ElementTree as SafeET
import numpy as np

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError, check_int
from vlcsim.luminaire import KEYS as LUMINAIRE_KEYS
from vlcsim.luminaire import Luminaire, from_properties, read_beam_file
from vlcsim.plugins import led_textures, register_plugins, rolling_shutter_class
from vlcsim.plugins.textures.vlc_led import waveform_spec_from_properties
from vlcsim.textures import ensure_textures, resolve_scene_files
from vlcsim.variant import mitsuba
from vlcsim.waveforms import Waveform, waveform_from_dict

#: The bundled scenes' folder (package data; a real folder: Mitsuba reads files by path).
SCENES_DIR = Path(resources.files("vlcsim") / "data" / "scenes")
TEXTURES_DIR = SCENES_DIR / "textures"
MAX_DEPTH = 64
_FORBIDDEN = {"include": "no <include> (scene files are self-contained)",
              "path": "no <path> (files are looked up in the scene's folder only)"}
_SCALARS = {"float": float, "integer": int, "boolean": None, "string": str}
_PARAM = re.compile(r"\$(\w+)")


def bundled_scenes() -> dict[str, Path]:
    """Name → path of the scenes shipped with the package (:data:`SCENES_DIR`)."""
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


def _bad(path, expected: str) -> ParameterError:
    return ParameterError("scene", str(path), expected)


def read_scene_xml(path, values: dict | None = None, params: dict | None = None) -> ET.Element:
    """Parse and check a scene file; return its root with every ``$name`` substituted.

    ``values`` fill the scene's declared parameters where it declares them (the camera's, which a
    scene may leave out); ``params`` must all be declared. The ``<default>`` elements are removed.
    """
    path = scene_path(path)
    try:
        root = SafeET.parse(path, forbid_dtd=True).getroot()
    except defusedxml.DefusedXmlException:
        raise _bad(path, "an XML file without DTD or entity declarations") from None
    except ET.ParseError as err:
        raise _bad(path, f"well-formed UTF-8 XML ({err})") from None
    except OSError as err:
        raise _bad(path, f"a readable file ({err.strerror})") from None
    if root.tag != "scene":
        raise _bad(path, f"a <scene> root element, not <{root.tag}>")
    defaults = {}
    for el in root.findall("default"):
        if el.get("name") is None or el.get("value") is None:
            raise _bad(path, "<default> elements with a name and a value")
        defaults[el.get("name")] = el.get("value")
        root.remove(el)
    unknown = set(params or {}) - set(defaults)
    if unknown:
        raise ParameterError("params", sorted(unknown), "parameters the scene declares: "
                             + ", ".join(sorted(defaults)))
    given = {k: v for k, v in (values or {}).items() if k in defaults}
    table = {**defaults, **given, **(params or {})}
    for el in root.iter():
        for attr, text in el.attrib.items():
            if "$" in text:
                el.set(attr, _PARAM.sub(lambda m: _parameter(path, table, m.group(1)), text))
    _check(root, path)
    return root


def _parameter(path, table: dict, name: str) -> str:
    if name not in table:
        raise _bad(path, f"a <default> for the parameter ${name}")
    return str(table[name])


def _floats(path, el, text, count=None, what="value") -> list[float]:
    try:
        out = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        out = []
    if not out or (count is not None and len(out) not in count) or \
            not all(math.isfinite(v) for v in out):
        n = "" if count is None else " or ".join(map(str, count)) + " "
        raise _bad(path, f"{n}finite numbers in <{el.tag} name={el.get('name')!r}> {what}, "
                   f"not {text!r}")
    return out


def _inside(path, folder: Path, name: str) -> None:
    if Path(name).is_absolute() or not (folder / name).resolve().is_relative_to(folder):
        raise _bad(path, f"files inside the scene's folder {folder}, not {name!r}")


def _check(root, path) -> None:
    folder = path.resolve().parent
    for el in root.iter():
        tag = el.tag
        if tag in _FORBIDDEN:
            raise _bad(path, _FORBIDDEN[tag])
        has_file = tag == "spectrum" and el.get("filename") is not None
        if tag in _SCALARS or tag in ("rgb", "spectrum"):
            if el.get("name") is None or (el.get("value") is None and not has_file):
                raise _bad(path, f"a name and a value on every <{tag}> (found {el.attrib})")
        if has_file:
            _inside(path, folder, el.get("filename"))
        value = el.get("value")
        if tag in ("float", "integer"):
            try:
                number = _SCALARS[tag](value)
            except ValueError:
                raise _bad(path, f"a {tag} in <{tag} name={el.get('name')!r}>, not {value!r}") \
                    from None
            if not math.isfinite(number):
                raise _bad(path, f"a finite {tag} in <{tag} name={el.get('name')!r}>")
        elif tag == "boolean" and value.lower() not in ("true", "false"):
            raise _bad(path, f"true or false in <boolean name={el.get('name')!r}>, not {value!r}")
        elif tag == "rgb":
            rgb = _floats(path, el, value, (1, 3))
            if el.get("name") == "radiance" and min(rgb) < 0:
                raise _bad(path, f"a radiance >= 0 W sr^-1 m^-2, not {value!r}")
        elif tag == "string" and el.get("name") in ("filename", "beam_file"):
            _inside(path, folder, value)
        elif tag in ("translate", "scale", "rotate"):
            for attr in ("x", "y", "z", "angle", "value"):
                if el.get(attr) is not None:
                    _floats(path, el, el.get(attr), what=attr)
        elif tag == "lookat":
            for attr in ("origin", "target", "up"):
                if attr != "up" or el.get(attr) is not None:
                    _floats(path, el, el.get(attr) or "", (3,), what=attr)
        elif tag == "matrix":
            _floats(path, el, value or "", (9, 16))
    sensors = root.findall("sensor")
    if len(sensors) != 1 or sensors[0].get("type") != "vlc_rolling_shutter":
        raise _bad(path, "one <sensor type=\"vlc_rolling_shutter\">")
    for film in root.iter("film"):
        filters = [f.get("type") for f in film.findall("rfilter")]
        if filters != ["box"]:
            raise _bad(path, "<rfilter type=\"box\"/> in the film (found "
                       + (", ".join(map(str, filters)) or "none, which Mitsuba makes gaussian")
                       + "): a wider filter spreads each row's light over neighbouring rows")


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
    luminaire: Luminaire | None = None
    core_radiance: float | None = None  # L₀ of a photometric LED (W·sr⁻¹·m⁻², mean channel)
    outline_m: np.ndarray | None = None  # (K, 3) world vertices of its outline, in order

    def to_dict(self) -> dict:
        d = {"id": self.led_id, "shape_id": self.shape_id, "waveform": self.waveform.to_dict()}
        if self.luminaire is not None:
            d["luminaire"] = self.luminaire.to_dict()
        if self.core_radiance is not None:
            d["core_radiance_w_sr_m2"] = self.core_radiance
        if self.centre_m is not None:
            d.update(centre_m=self.centre_m.tolist(), normal=self.normal.tolist(),
                     size_m=self.size_m.tolist(), area_m2=self.area_m2)
        return d


def _xml_value(el):
    v = el.get("value")
    return {"float": float, "integer": int, "boolean": lambda s: s.lower() == "true"}.get(
        el.tag, str)(v)


def parse_leds(path, root: ET.Element | None = None) -> list[LedInfo]:
    """LEDs declared in a scene XML (ids and waveforms; no geometry, no Mitsuba needed)."""
    path = scene_path(path)
    root = read_scene_xml(path) if root is None else root
    in_shapes = {id(t) for shape in root.iter("shape") for t in shape.iter("texture")}
    leds = []
    for tex in root.iter("texture"):
        if tex.get("type") != "vlc_led":
            continue
        if id(tex) not in in_shapes:
            raise _bad(path, "every vlc_led texture inside an area emitter of a <shape>")
    for shape in root.iter("shape"):
        for tex in shape.iter("texture"):
            if tex.get("type") != "vlc_led":
                continue
            props = {el.get("name"): _xml_value(el) for el in tex
                     if el.tag in ("float", "integer", "string", "boolean")}
            led_id = props.pop("led_id", shape.get("id"))
            if led_id is None or shape.get("id") is None:
                raise _bad(path, "an id on every LED shape (<shape id=…>) and its vlc_led")
            photometric = [k for k in ("intensity_cd", "flux_lm") if k in props]
            declared = tex.find("rgb[@name='radiance']") is not None
            if declared == bool(photometric) or len(photometric) > 1:
                raise _bad(path, f"either an <rgb name=\"radiance\"> or one of intensity_cd/"
                           f"flux_lm in the vlc_led of LED {led_id!r}")
            try:
                spec = waveform_spec_from_properties(props)
            except ParameterError as err:
                raise _bad(path, f"a valid waveform for LED {led_id!r} ({err})") from None
            try:
                luminaire = _luminaire(path, shape, tex, props)
            except ParameterError as err:
                raise _bad(path, f"a valid luminaire for LED {led_id!r} ({err})") from None
            leds.append(LedInfo(led_id=str(led_id), shape_id=shape.get("id"),
                                waveform=waveform_from_dict(spec), luminaire=luminaire))
    ids = [led.led_id for led in leds]
    if len(set(ids)) != len(ids):
        raise ParameterError("led_id", ids, f"distinct LED ids in {path}")
    return leds


def _luminaire(path, shape, tex, props: dict) -> Luminaire:
    """The LED's :class:`~vlcsim.luminaire.Luminaire`; rewrites ``tex`` for Mitsuba: the shape's
    type as ``luminaire_shape``, a ``beam_file`` read into ``beam_table``, a photometric LED's
    ``colour`` (raw-camera channel ratios, default 1) as its ``radiance`` normalized to mean 1
    (the scene loader sets the level through the texture's gain)."""
    own = {k: v for k, v in props.items() if k in LUMINAIRE_KEYS}
    if "beam_file" in own:
        el = tex.find("string[@name='beam_file']")
        beam = read_beam_file(path.resolve().parent / own.pop("beam_file"))
        tex.remove(el)
        text = ", ".join(f"{a:g}:{v:.9g}" for a, v in zip(beam.angles_deg, beam.relative, strict=True))
        ET.SubElement(tex, "string", name="beam_table", value=text)
        own["beam_table"] = text
        own.setdefault("beam", "table")
    kind = shape.get("type")
    if kind in ("disk", "rectangle"):
        if tex.find("string[@name='luminaire_shape']") is None:
            ET.SubElement(tex, "string", name="luminaire_shape", value=kind)
        own.setdefault("luminaire_shape", kind)       # a declared dome ("sphere") stays one
    luminaire = from_properties(own)
    if not luminaire.trivial and kind not in ("disk", "rectangle"):
        raise ParameterError("shape", kind, "a disk or rectangle for a beam or radiance profile")
    if luminaire.photometric:
        el = tex.find("rgb[@name='colour']")
        colour = _floats(path, el, el.get("value"), (1, 3)) if el is not None else [1.0]
        if min(colour) < 0 or max(colour) <= 0:
            raise ParameterError("colour", colour, "channel ratios >= 0, not all 0")
        if el is not None:
            tex.remove(el)
        mean = float(np.mean(colour))
        ET.SubElement(tex, "rgb", name="radiance", value=", ".join(f"{c / mean:.9g}" for c in colour))
    return luminaire


@dataclass
class Scene:
    """A loaded scene: Mitsuba scene, its LEDs (with geometry), plugin handles and camera.

    ``camera``, ``spp``, ``max_depth``, ``spectral`` and ``motion_blur`` are what the scene was
    loaded with: a render of it cannot change them.
    """

    name: str
    path: Path
    camera: CameraPreset
    spp: int
    mi_scene: object
    leds: list[LedInfo]
    textures: dict = field(repr=False)
    sensor: object = field(repr=False)
    max_depth: int = 4
    spectral: object = None
    cache: dict = field(default_factory=dict, repr=False)  # per-scene renderer state
    motion_blur: bool = False

    @property
    def world_from_camera(self) -> np.ndarray:
        """The scene camera's pose (4×4, OpenCV camera convention, metres)."""
        return self.sensor.world_from_camera.copy()


def load_scene(scene, *, camera: CameraPreset, spp: int = 16, max_depth: int = 4,
               params: dict | None = None, spectral=None,
               camera_position_m=None, motion_blur: bool = False) -> Scene:
    """Load a bundled scene or XML file for ``camera`` (size and intrinsics) at ``spp``.

    ``params`` sets other scene parameters (e.g. ``{"ambient": 0.05}``, W·sr⁻¹·m⁻²). An
    ``ambient`` emitter whose radiance is 0 is left out: Mitsuba picks emitters uniformly for
    next-event estimation, so a dark one would waste samples, and spectral variants refuse it.
    ``spectral`` (a :class:`vlcsim.spectral.SpectralCamera`, spectral variants only) gives the
    LEDs their SPD at the declared level and the film the camera's channel sensitivities: the
    frame is raw camera RGB. ``camera_position_m`` (world m) fills ``$cam_x $cam_y $cam_z``
    where the scene declares them (LEDs turned towards the camera, e.g. ``luxapose_rig``'s domes).
    ``motion_blur`` opens the sensor's shutter (``shutter_close`` = 1) so that each ray draws a
    time sample: renders may then give several camera poses per row's exposure (motion blur in
    one pass, ``render(pose_samples=…)``); it costs one more random number per path.
    """
    path = scene_path(scene)
    spp = check_int("spp", spp, 1)
    max_depth = check_int("max_depth", max_depth, 1, MAX_DEPTH)
    values = {"width": camera.width, "height": camera.height, "spp": spp, "fx": camera.fx_px,
              "fy": camera.fy_px, "cx": camera.cx_px, "cy": camera.cy_px, "max_depth": max_depth}
    if camera_position_m is not None:
        position = np.asarray(camera_position_m, dtype=np.float64)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ParameterError("camera_position_m", camera_position_m, "a finite (x, y, z) in m")
        values |= {"cam_x": f"{position[0]:.6f}", "cam_y": f"{position[1]:.6f}",
                   "cam_z": f"{position[2]:.6f}"}
    root = read_scene_xml(path, values, params)
    if motion_blur:
        sensor_el = root.find("sensor")
        for el in sensor_el.findall("float[@name='shutter_close']"):
            sensor_el.remove(el)
        ET.SubElement(sensor_el, "float", name="shutter_close", value="1")
    leds = parse_leds(path, root)
    for el in [e for e in root if e.tag == "emitter" and e.get("id") == "ambient"]:
        rgb = el.find("rgb[@name='radiance']")
        if rgb is not None and max(_floats(path, rgb, rgb.get("value"))) == 0.0:
            root.remove(el)
    mi = mitsuba()
    if spectral is not None:
        if not mi.is_spectral:
            raise ParameterError("spectral", mi.variant(), "a spectral variant (set "
                                 "VLCSIM_VARIANT=llvm_ad_spectral or cuda_ad_spectral)")
        _make_spectral(root, spectral, {led.led_id: led.luminaire for led in leds})
    register_plugins(mi)
    textures_root = bundled_textures()
    bundled = path.resolve().parent == SCENES_DIR.resolve()
    mi_scene = _mitsuba_load(mi, path, root, textures_root if bundled else None)
    kinds = {s.get("id"): s.get("type") for s in root.iter("shape")}
    sensor, textures, with_geometry = _attach(mi, mi_scene, leds, kinds, path, spectral)
    return Scene(name=path.stem, path=path, camera=camera, spp=spp, mi_scene=mi_scene,
                 leds=with_geometry, textures=textures, sensor=sensor, max_depth=max_depth,
                 spectral=spectral, motion_blur=bool(motion_blur))


def load_scene_dict(scene_dict: dict, *, name: str, leds: list[LedInfo], camera: CameraPreset,
                    spp: int, max_depth: int = 4, motion_blur: bool = False) -> Scene:
    """Load a scene built as a Mitsuba dict (``mi.load_dict``, e.g. by :mod:`vlcsim.population`).

    ``scene_dict`` holds one ``vlc_rolling_shutter`` sensor (its film ``width``×``height`` and
    intrinsics those of ``camera``) and, for every entry of ``leds`` (ids, waveforms and
    luminaires; geometry is read back from the loaded shapes), a ``disk`` or ``rectangle``
    shape with that ``shape_id`` whose area emitter's radiance is a ``vlc_led`` texture. A
    photometric LED's level is set from its luminaire, as :func:`load_scene` does. ``Scene.path``
    is the name (there is no file). ``motion_blur``: the sensor's shutter is open
    (``shutter_close`` = 1), as :func:`load_scene` makes it.
    """
    if motion_blur:
        scene_dict = {**scene_dict, "sensor": {**scene_dict["sensor"], "shutter_close": 1.0}}
    mi = mitsuba()
    register_plugins(mi)
    try:
        # optimize=False, as load_scene: the same dict gives the same bytes in every process.
        mi_scene = mi.load_dict(scene_dict, optimize=False)
    except (RuntimeError, TypeError) as err:
        lines = [re.sub(r"^\[[\w.]+:\d+\]\s*", "", s).strip() for s in str(err).splitlines()]
        raise ParameterError("scene", name, "a scene dict Mitsuba can load ("
                             + "; ".join(s for s in lines if s) + ")") from None
    kinds = {k: "quad" if v.get("type") == "ply" else v.get("type") for k, v in scene_dict.items()
             if isinstance(v, dict)}
    sensor, textures, with_geometry = _attach(mi, mi_scene, leds, kinds, name, None)
    return Scene(name=name, path=Path(name), camera=camera, spp=spp, mi_scene=mi_scene,
                 leds=with_geometry, textures=textures, sensor=sensor, max_depth=max_depth,
                 motion_blur=bool(motion_blur))


def _attach(mi, mi_scene, leds: list[LedInfo], kinds: dict, path, spectral):
    """The loaded scene's sensor, ``{led_id: vlc_led texture}`` in ``leds``' order and the LEDs
    with their geometry (centre, normal, size, area, outline; photometric gain set)."""
    sensor = mi_scene.sensors()[0]
    if not isinstance(sensor, rolling_shutter_class(mi)):
        raise _bad(path, "a scene whose sensor is 'vlc_rolling_shutter'")
    found = led_textures(mi, mi_scene)
    # The scene's declared order, not the (parallel) creation order: compose sums in this order.
    textures = {}
    for led in leds:
        if found.get(led.led_id, (None,))[0] != led.shape_id:
            raise _bad(path, f"the vlc_led of LED {led.led_id!r} as the radiance of the area "
                       f"emitter of shape {led.shape_id!r}")
        textures[led.led_id] = found[led.led_id][1]
    shapes = {s.id(): s for s in mi_scene.shapes()}
    with_geometry = []
    for led in leds:
        shape = shapes[led.shape_id]
        ps = shape.sample_position(0.0, mi.Point2f(0.5, 0.5))
        centre, normal = np.array(ps.p, dtype=np.float64).ravel(), np.array(ps.n, np.float64).ravel()
        if kinds[led.shape_id] == "quad":   # a rectangle as a mesh: its centre and face normal
            quad = _outline_m(mi, shape, "quad")
            centre = quad.mean(axis=0)
            normal = np.cross(quad[1] - quad[0], quad[2] - quad[0])
            normal = normal / np.linalg.norm(normal) * np.sign(np.dot(normal, np.array(ps.n).ravel()))
        bbox = shape.bbox()
        area = float(shape.surface_area()[0])
        core = None
        if led.luminaire.photometric:
            from vlcsim.spectral import DEFAULT_CAMERA

            core = led.luminaire.core_radiance(area, spectral.camera_sensitivities
                                               if spectral is not None else DEFAULT_CAMERA)
            textures[led.led_id].set_gain(core)
        with_geometry.append(LedInfo(
            led_id=led.led_id, shape_id=led.shape_id, waveform=led.waveform,
            centre_m=centre, normal=normal,
            size_m=np.array(bbox.max, dtype=np.float64) - np.array(bbox.min, dtype=np.float64),
            area_m2=area, luminaire=led.luminaire, core_radiance=core,
            outline_m=_outline_m(mi, shape, kinds[led.shape_id])))
    return sensor, textures, with_geometry


#: Vertices of the polygon that stands for a disc's outline (the centroid of its image is then
#: exact to ~1e-3 of the perspective shift between that centroid and the centre's image).
DISC_OUTLINE_VERTICES = 64


def _outline_m(mi, shape, kind: str) -> np.ndarray | None:
    """World vertices (K, 3) of an emitting shape's outline, in order around it: a ``rectangle``'s
    four corners, a ``disk`` as a :data:`DISC_OUTLINE_VERTICES`-gon (its ``to_world`` applied to
    the unit square / circle), a ``quad`` mesh's four vertices; ``None`` for other shapes (a
    sphere's silhouette depends on the view)."""
    if kind == "quad":    # a PLY of two triangles (vlcsim.population.rooms._quad), in order
        return np.array(mi.traverse(shape)["vertex_positions"], dtype=np.float64).reshape(-1, 3)
    if kind not in ("rectangle", "disk"):
        return None
    if kind == "rectangle":
        local = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    else:
        a = 2 * np.pi * np.arange(DISC_OUTLINE_VERTICES) / DISC_OUTLINE_VERTICES
        local = np.c_[np.cos(a), np.sin(a)]
    to_world = np.array(mi.traverse(shape)["to_world"].matrix, dtype=np.float64).reshape(4, 4)
    return (np.c_[local, np.zeros(len(local)), np.ones(len(local))] @ to_world.T)[:, :3]


def bundled_textures() -> Path:
    """The folder whose ``textures/`` holds the bundled scenes' textures, written if missing:
    :data:`SCENES_DIR`, or the user's cache folder where the package's folder is read-only."""
    try:
        ensure_textures(TEXTURES_DIR)
        return SCENES_DIR
    except OSError:  # an installed package in a read-only place
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        ensure_textures(cache / "vlcsim" / "scenes" / "textures")
        return cache / "vlcsim" / "scenes"


def _mitsuba_load(mi, path: Path, root: ET.Element, textures_root: Path | None = None):
    """Mitsuba scene from the checked XML; Mitsuba's own complaints become one-line errors.
    ``textures_root``: a second folder to look relative file names up in (after the scene's)."""
    # Every file name made absolute here, in the scene's real folder (where _check looked) and
    # then textures_root: Mitsuba's resolver would fall back on the working directory.
    folders = [path.resolve().parent] + ([textures_root] if textures_root is not None else [])
    root = resolve_scene_files(root, folders, scene=path)
    resolver = mi.file_resolver()
    saved = [resolver[i] for i in range(len(resolver))]
    resolver.prepend(str(path.resolve().parent))
    try:
        # optimize=False: Mitsuba's shape merging orders shapes (hence emitter sampling and every
        # random draw) differently from one process to the next; without it renders are
        # reproducible byte for byte.
        return mi.load_string(ET.tostring(root, encoding="unicode"), optimize=False)
    except RuntimeError as err:
        lines = [re.sub(r"^\[[\w.]+:\d+\]\s*", "", s).strip() for s in str(err).splitlines()]
        raise _bad(path, "a scene Mitsuba can load (" + "; ".join(s for s in lines if s) + ")") \
            from None
    finally:
        resolver.clear()
        for entry in saved:
            resolver.append(entry)


def _make_spectral(root, spectral, luminaires: dict) -> None:
    """Give every ``vlc_led`` the SPD of ``spectral`` at its declared level, the film the camera's
    channel sensitivities.

    The declared radiance's channel mean becomes the mean raw-camera channel radiance of the LED
    (:meth:`vlcsim.spectral.SpectralCamera.led_spectrum`), so RGB and spectral renders of the LED
    read the same level. An LED whose luminaire names its ``spd`` gets that spectrum.
    """
    from dataclasses import replace

    from vlcsim.spectral import spectrum_string  # scipy: only for spectral scenes

    for shape in root.iter("shape"):
        for tex in shape.iter("texture"):
            if tex.get("type") != "vlc_led":
                continue
            led_id = next((e.get("value") for e in tex if e.get("name") == "led_id"), shape.get("id"))
            own = luminaires.get(led_id)
            camera = replace(spectral, led_spd=own.spd) if own is not None and own.spd else spectral
            for el in [e for e in tex if e.get("name") == "radiance"]:
                level = float(np.mean([float(v) for v in el.get("value").replace(",", " ").split()]))
                tex.remove(el)
                ET.SubElement(tex, "spectrum", name="radiance",
                              value=spectrum_string(camera.led_spectrum(level)))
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
    if isinstance(scene, Scene):
        return list(scene.leds)
    return load_scene(scene, camera=get_preset("generic640").scaled(16), spp=1).leds
