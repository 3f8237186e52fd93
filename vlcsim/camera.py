"""Camera presets: intrinsics, rolling-shutter timing and sensor parameters in one object.

The sensor parameters (lens, quantum efficiency, noise, gain, ADC) are used by
:mod:`vlcsim.sensor`; their meaning and units are documented on :class:`CameraPreset` and in
``docs/sensor.md``.

Pose convention (used by every stage): a camera pose is ``world_from_camera``, a 4×4 matrix whose
columns are the camera's x (image right), y (image down) and z (optical axis, forward) axes and its
centre, in world coordinates (OpenCV's camera frame). World frame: x, y horizontal, z up (metres).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from vlcsim.errors import (
    ParameterError,
    check_int,
    check_numbers,
    check_range,
    check_value,
)
from vlcsim.timing import EXPOSURE_ROUNDINGS, RollingShutter, integration_window_s

BAYER_PATTERNS = ("RGGB", "BGGR", "GRBG", "GBRG")
#: Representative wavelength of the R, G, B channels (m); sets the photon energy h·c₀/λ.
CHANNEL_WAVELENGTHS_M = (610e-9, 540e-9, 465e-9)


@dataclass(frozen=True)
class CameraPreset:
    """A camera: image size, pinhole intrinsics, OpenCV distortion, rolling-shutter timing, sensor.

    Attributes are in pixels (``*_px``), seconds (``*_s``), metres (``*_m``), electrons (``*_e``)
    or digital numbers (``*_dn``). ``distortion`` is OpenCV's ``(k1, k2, p1, p2, k3)``.

    Sensor attributes (EMVA 1288 model; every noise value is an input-referred standard deviation):

    f_number, lens_transmittance : float
        Relative aperture N and lens transmittance T of Eq. 2.2–2.3.
    vignetting_corner : float
        Optical vignetting v(θ) at the image corner (1 = none); v falls quadratically with the
        normalized image radius. The natural cos⁴θ fall-off is applied separately.
    quantum_efficiency : tuple
        Band-averaged QE of the R, G, B channels (electrons per photon, CFA included).
    full_well_e, read_noise_e, dark_current_e_per_s : float
        Full-well capacity, temporal read noise, mean dark current.
    prnu : float
        Photo-response non-uniformity, relative standard deviation of the per-pixel gain.
    dsnu_e, row_noise_e, column_fpn_e : float
        Dark-signal non-uniformity (fixed per pixel), row noise (a new random offset per row in
        every frame) and column fixed-pattern noise (fixed per column).
    bit_depth, black_level_dn : int, float
        ADC resolution (white level ``2**bit_depth - 1``) and the black-level offset.
    base_iso, base_gain_dn_per_e : float
        ISO at analog gain 1 and the system gain K there; K scales with ISO/base_iso.
        ``base_gain_dn_per_e=None`` means ``K = (white − black)/full_well``: at base ISO a full
        well reads exactly the white level.
    max_iso : float
        Highest ISO accepted (default 6400); the sensor takes ISO in ``[base_iso, max_iso]``.
    bayer_pattern : str
        Colour-filter layout used when the sensor is asked for a mosaic (``bayer=True``).
    exposure_rounding : str
        How the sensor turns a requested exposure into its integration window
        (:meth:`integration_time_s`, :data:`vlcsim.timing.EXPOSURE_ROUNDINGS`): ``"none"`` (the
        default) integrates for the request; ``"floor"``/``"nearest"`` for a whole number (≥ 1)
        of line periods, the request truncated/rounded, as a CMOS sensor whose integration time
        is programmed in lines.
    exposure_step_s : float, optional
        The line period the integration time is counted in; ``None`` means ``row_time_s``.
        :meth:`scaled` sets it to the full sensor's τ_row (a binned row still integrates whole
        native lines).
    isp : dict, optional
        The phone's ISP settings as read from a camera file (kept as given; not compared).
    """

    name: str
    width: int
    height: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    row_time_s: float
    exposure_s: float
    distortion: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)
    blanking_s: float = 0.0
    pixel_pitch_m: float = 1.5e-6
    source: str = ""
    f_number: float = 2.0
    lens_transmittance: float = 0.9
    vignetting_corner: float = 1.0
    quantum_efficiency: tuple = (0.45, 0.55, 0.45)
    full_well_e: float = 6000.0
    read_noise_e: float = 2.0
    dark_current_e_per_s: float = 10.0
    prnu: float = 0.01
    dsnu_e: float = 0.5
    row_noise_e: float = 0.3
    column_fpn_e: float = 0.3
    bit_depth: int = 10
    black_level_dn: float = 64.0
    base_iso: float = 100.0
    base_gain_dn_per_e: float | None = None
    bayer_pattern: str = "RGGB"
    max_iso: float = 6400.0
    exposure_rounding: str = "none"
    exposure_step_s: float | None = None
    isp: dict | None = field(default=None, compare=False)

    def __post_init__(self):
        # Every value type- and range-checked (check_value: no bools, strings, NaN or inf), so
        # that a camera file's `cx_px = nan` or `width = "320"` is refused where it is read.
        for name, kind, low, high, unit in CHECKS:
            object.__setattr__(self, name, check_value(name, getattr(self, name), kind, low, high,
                                                       unit=unit, low_open=low == 0 and name
                                                       in POSITIVE))
        for name in ("name", "source", "bayer_pattern", "exposure_rounding"):
            if not isinstance(getattr(self, name), str):
                raise ParameterError(name, getattr(self, name), "a string")
        if self.isp is not None and not isinstance(self.isp, dict):
            raise ParameterError("isp", self.isp, "a table of ISP settings")
        qe = check_numbers("quantum_efficiency", self.quantum_efficiency, 3, "number", 0, 1,
                           low_open=True)
        object.__setattr__(self, "quantum_efficiency", tuple(qe))
        dist = check_numbers("distortion", self.distortion, 5, "number", -MAX_DISTORTION,
                             MAX_DISTORTION)
        object.__setattr__(self, "distortion", tuple(dist))
        check_range("black_level_dn", self.black_level_dn, 0, self.white_level_dn, high_open=True)
        check_range("max_iso", self.max_iso, self.base_iso, 1e6)
        if self.base_gain_dn_per_e is not None:
            object.__setattr__(self, "base_gain_dn_per_e", check_value(
                "base_gain_dn_per_e", self.base_gain_dn_per_e, "number", 0, 1e6, unit="DN/e-",
                low_open=True))
        if self.exposure_step_s is not None:
            object.__setattr__(self, "exposure_step_s", check_value(
                "exposure_step_s", self.exposure_step_s, "number", 0, 1.0, unit="s",
                low_open=True))
        if self.exposure_rounding not in EXPOSURE_ROUNDINGS:
            raise ParameterError("exposure_rounding", self.exposure_rounding,
                                 "one of " + ", ".join(EXPOSURE_ROUNDINGS))
        if self.bayer_pattern not in BAYER_PATTERNS:
            raise ParameterError("bayer_pattern", self.bayer_pattern,
                                 "one of " + ", ".join(BAYER_PATTERNS))

    @property
    def white_level_dn(self) -> int:
        """Largest ADC output, ``2**bit_depth - 1`` (DN)."""
        return 2 ** self.bit_depth - 1

    @property
    def gain_at_base_iso_dn_per_e(self) -> float:
        """System gain K at base ISO (DN/e⁻): ``base_gain_dn_per_e``, or by default
        ``(white − black)/full_well``, so that a full well reads exactly white."""
        if self.base_gain_dn_per_e is not None:
            return float(self.base_gain_dn_per_e)
        return (self.white_level_dn - self.black_level_dn) / self.full_well_e

    def check_iso(self, iso: float) -> float:
        """``float(iso)`` if it lies in ``[base_iso, max_iso]``, else a ParameterError."""
        return check_range("iso", iso, self.base_iso, self.max_iso)

    def gain_dn_per_e(self, iso: float) -> float:
        """System gain K at ``iso`` in ``[base_iso, max_iso]``: ``K_base·iso/base_iso`` (DN/e⁻)."""
        return self.gain_at_base_iso_dn_per_e * self.check_iso(iso) / self.base_iso

    @property
    def unity_gain_iso(self) -> float:
        """The ISO at which K = 1 DN/e⁻."""
        return self.base_iso / self.gain_at_base_iso_dn_per_e

    def saturation_capacity_e(self, iso: float) -> float:
        """Signal (e⁻ above black) at which the output saturates: full well or ADC range."""
        adc_e = (self.white_level_dn - self.black_level_dn) / self.gain_dn_per_e(iso)
        return min(self.full_well_e, adc_e)

    @property
    def pixel_area_m2(self) -> float:
        """Light-collecting pixel area, pitch² (m²); the QE includes the fill factor."""
        return self.pixel_pitch_m ** 2

    @property
    def camera_matrix(self) -> np.ndarray:
        """3×3 intrinsic matrix K (pixels)."""
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px],
                         [0.0, 0.0, 1.0]])

    @property
    def fov_y_deg(self) -> float:
        """Vertical field of view (degrees) of the pinhole model."""
        return float(np.degrees(2 * np.arctan(0.5 * self.height / self.fy_px)))

    @property
    def fov_x_deg(self) -> float:
        """Horizontal field of view (degrees) of the pinhole model."""
        return float(np.degrees(2 * np.arctan(0.5 * self.width / self.fx_px)))

    @property
    def frame_period_s(self) -> float:
        """τ_frame = height·τ_row + blanking (s)."""
        return self.height * self.row_time_s + self.blanking_s

    def integration_time_s(self, requested_s: float | None = None, *,
                           row_time_s: float | None = None) -> float:
        """The window (s) the rows integrate when ``requested_s`` (default: the preset's
        ``exposure_s``) is asked for: :attr:`exposure_rounding` applied in whole line periods
        (:attr:`exposure_step_s`, else ``row_time_s``, else the preset's τ_row;
        :func:`vlcsim.timing.integration_window_s`). Idempotent: a window already that long
        is returned unchanged."""
        requested = self.exposure_s if requested_s is None else requested_s
        line = self.exposure_step_s
        if line is None:
            line = self.row_time_s if row_time_s is None else row_time_s
        return integration_window_s(requested, line_time_s=line, rounding=self.exposure_rounding)

    def rolling_shutter(self, *, exposure_s: float | None = None, row_time_s: float | None = None,
                        blanking_s: float | None = None, t0_s: float = 0.0) -> RollingShutter:
        """The preset's timing as a :class:`RollingShutter`; ``None`` keeps the preset's value.

        The one place where a camera's timing is built: rendering, sweeps and the detector use it.
        ``exposure_s`` is the exposure asked for; the timing's window is
        :meth:`integration_time_s` of it (``requested_exposure_s`` keeps the request).
        """
        requested = self.exposure_s if exposure_s is None else exposure_s
        row_time = self.row_time_s if row_time_s is None else row_time_s
        window = self.integration_time_s(requested, row_time_s=row_time)
        return RollingShutter(
            rows=self.height, columns=self.width, row_time_s=row_time, exposure_s=window,
            blanking_s=self.blanking_s if blanking_s is None else blanking_s, t0_s=t0_s,
            requested_exposure_s=requested)

    def scaled(self, width: int, height: int | None = None) -> CameraPreset:
        """The same camera binned/resampled to ``width``×``height`` pixels.

        The field of view and the frame period stay the same: focal lengths and principal point
        scale with the image, τ_row scales by ``old_rows/new_rows`` and the pixel pitch grows.
        ``height`` defaults to the value that keeps the aspect ratio. An aspect ratio that differs
        from the preset's by more than 1% is refused.

        The sensor behaves like the full sensor averaged over ``n = bx·by`` pixel bins
        (``bx = old_width/width``, ``by = old_height/height``): a binned pixel collects n times the
        light, so full well and dark current scale by n and the gain by 1/n (same DN for the same
        radiance); independent noises add in quadrature (read noise and DSNU ×√n, PRNU ×1/√n);
        a row offset is shared by the bx pixels of a row (row noise ×bx·√by), a column offset by
        the by pixels of a column (column FPN ×by·√bx).
        """
        width = check_int("width", width, 1)
        if height is None:
            height = max(1, round(width * self.height / self.width))
        height = check_int("height", height, 1)
        sx, sy = width / self.width, height / self.height
        if abs(sx / sy - 1) > 0.01:
            raise ParameterError("height", height, f"about {width * self.height / self.width:.0f} "
                                 f"(the aspect ratio {self.width}:{self.height} of camera "
                                 f"'{self.name}')")
        bx, by = 1 / sx, 1 / sy
        n = bx * by
        step = {} if self.exposure_rounding == "none" else {
            "exposure_step_s": self.row_time_s if self.exposure_step_s is None
            else self.exposure_step_s}
        return replace(self, **step, width=width, height=height, fx_px=self.fx_px * sx,
                       fy_px=self.fy_px * sy, cx_px=(self.cx_px + 0.5) * sx - 0.5,
                       cy_px=(self.cy_px + 0.5) * sy - 0.5,
                       row_time_s=self.row_time_s / sy,
                       pixel_pitch_m=self.pixel_pitch_m * float(np.sqrt(n)),
                       full_well_e=self.full_well_e * n,
                       dark_current_e_per_s=self.dark_current_e_per_s * n,
                       base_gain_dn_per_e=self.gain_at_base_iso_dn_per_e / n,
                       read_noise_e=self.read_noise_e * float(np.sqrt(n)),
                       dsnu_e=self.dsnu_e * float(np.sqrt(n)),
                       prnu=self.prnu / float(np.sqrt(n)),
                       row_noise_e=self.row_noise_e * bx * float(np.sqrt(by)),
                       column_fpn_e=self.column_fpn_e * by * float(np.sqrt(bx)))

    def cropped(self, width: int, height: int, *, x0: int | None = None,
                y0: int | None = None) -> CameraPreset:
        """A ``width``×``height`` region of interest of the same sensor, its top-left pixel at
        ``(x0, y0)`` (default: centred).

        Pixels, focal lengths and τ_row are unchanged (the frame period shrinks with the rows);
        the principal point moves with the crop.
        """
        width = check_int("width", width, 1, self.width)
        height = check_int("height", height, 1, self.height)
        x0 = (self.width - width) // 2 if x0 is None else check_int("x0", x0, 0, self.width - width)
        y0 = (self.height - height) // 2 if y0 is None else check_int("y0", y0, 0,
                                                                       self.height - height)
        return replace(self, width=width, height=height, cx_px=self.cx_px - x0,
                       cy_px=self.cy_px - y0)

    def to_dict(self) -> dict:
        """Plain-dict form (for metadata and ``vlcsim cameras --json``)."""
        d = asdict(self)
        d["distortion"] = list(self.distortion)
        d["quantum_efficiency"] = list(self.quantum_efficiency)
        return d

    def to_file(self, path) -> Path:
        """Write the camera as a camera file (``.toml`` or ``.json``, atomically); read it back
        with :func:`get_preset` (``load_camera``). ``None`` values are left out."""
        import json

        from vlcsim.io import atomic_path

        path = Path(path)
        suffix = camera_file_suffix(path)
        d = {k: v for k, v in self.to_dict().items() if v is not None}
        with atomic_path(path) as tmp:
            if suffix == ".json":
                tmp.write_text(json.dumps(d, indent=2) + "\n")
            else:
                import tomli_w

                tmp.write_text(tomli_w.dumps(d))
        return path


#: Largest image side (px) of a camera (OpenCV's own bound on a decoded image's side).
MAX_SIDE_PX = 2**20
#: Largest magnitude of an OpenCV distortion coefficient accepted.
MAX_DISTORTION = 1e6
#: Type and range of every scalar of :class:`CameraPreset`: (field, kind, low, high, unit); a
#: field in POSITIVE excludes its lower bound 0. Generous: they keep out nonsense (NaN, 1e300,
#: a negative time), not unusual cameras (a sensor binned to one pixel keeps its frame period).
CHECKS = (
    ("width", "integer", 1, MAX_SIDE_PX, "px"), ("height", "integer", 1, MAX_SIDE_PX, "px"),
    ("fx_px", "number", 0, 1e7, "px"), ("fy_px", "number", 0, 1e7, "px"),
    ("cx_px", "number", -1e7, 1e7, "px"), ("cy_px", "number", -1e7, 1e7, "px"),
    ("row_time_s", "number", 0, 1.0, "s"), ("exposure_s", "number", 0, 3600.0, "s"),
    ("blanking_s", "number", 0, 3600.0, "s"), ("pixel_pitch_m", "number", 0, 1.0, "m"),
    ("f_number", "number", 0, 1e3, ""), ("full_well_e", "number", 0, 1e15, "e-"),
    ("read_noise_e", "number", 0, 1e12, "e-"), ("dark_current_e_per_s", "number", 0, 1e15, "e-/s"),
    ("prnu", "number", 0, 1.0, ""), ("dsnu_e", "number", 0, 1e12, "e-"),
    ("row_noise_e", "number", 0, 1e12, "e-"), ("column_fpn_e", "number", 0, 1e12, "e-"),
    ("bit_depth", "integer", 1, 16, "bits"), ("black_level_dn", "number", 0, 2**16, "DN"),
    ("base_iso", "number", 0, 1e6, ""), ("max_iso", "number", 0, 1e6, ""),
    ("lens_transmittance", "number", 0, 1, ""), ("vignetting_corner", "number", 0, 1, ""),
)
POSITIVE = {"fx_px", "fy_px", "row_time_s", "exposure_s", "pixel_pitch_m", "f_number",
            "full_well_e", "base_iso", "max_iso", "lens_transmittance", "vignetting_corner"}
#: How many camera files a ``base = "…"`` chain may pass through.
MAX_BASE_CHAIN = 8


def _centred(width: int, height: int) -> dict:
    return {"width": width, "height": height, "cx_px": (width - 1) / 2, "cy_px": (height - 1) / 2}


PRESETS: dict[str, CameraPreset] = {
    p.name: p for p in [
        # Thesis §3.1/Fig. 3.2: iPhone 6 rear camera at 3264×2448, τ_row = 12.65 µs measured,
        # exposures 1/1000 s. Focal length 4.15 mm, f/2.2, 1.5 µm pixels (Apple spec) → 2767 px.
        # ISO range 32–2112 (AVCaptureDevice min/maxISO of the iPhone 6 back camera). The sensor
        # (Sony 8 MP, 1.5 µm BSI) has no public datasheet: full well, read/row/column noise, dark
        # current, PRNU/DSNU and QE are typical values for 1.5 µm BSI phone pixels (estimates;
        # cf. ISETCam's IMX363 below), 10-bit readout with black level 64 as Sony phone sensors.
        CameraPreset(name="iphone6", **_centred(3264, 2448), fx_px=2767.0, fy_px=2767.0,
                     row_time_s=12.65e-6, exposure_s=1e-3, pixel_pitch_m=1.5e-6,
                     f_number=2.2, lens_transmittance=0.9, vignetting_corner=0.8,
                     quantum_efficiency=(0.45, 0.55, 0.45), full_well_e=4500.0,
                     read_noise_e=2.5, dark_current_e_per_s=25.0, prnu=0.008, dsnu_e=0.5,
                     row_noise_e=0.5, column_fpn_e=0.3, bit_depth=10, black_level_dn=64.0,
                     base_iso=32.0, max_iso=2112.0,
                     source="Li 2016 thesis §3.1 (τ_row); Apple iPhone 6 spec (4.15 mm, f/2.2, "
                            "1.5 µm); sensor noise: typical 1.5 µm BSI values (estimates)"),
        # Google Pixel 4 main camera, Sony IMX363: ISETCam sensorIMX363.m (rowcol [3024 4032],
        # 1.4 µm, isounitygain 55 = ISO at analog gain 1, 10 bit, digital black level 64, white
        # level 1023, well capacity 6000 e-, read noise 5 e-, PRNU 0.7 %, DSNU 0, dark voltage 0;
        # conversion gain = voltage swing / well capacity, so K = 1023/6000 DN/e- at ISO 55).
        # ISETCam has no row or column noise. Lens: 4.38 mm, f/1.7 (Google spec) → 3129 px.
        # τ_row: full 3024-row readout in 1/30 s (estimate; not published). ISO range: none
        # published here; the default maximum 6400 (as generic640).
        CameraPreset(name="pixel4", **_centred(4032, 3024), fx_px=3129.0, fy_px=3129.0,
                     row_time_s=1 / (30 * 3024), exposure_s=1e-3, pixel_pitch_m=1.4e-6,
                     f_number=1.7, lens_transmittance=0.9, vignetting_corner=1.0,
                     quantum_efficiency=(0.45, 0.55, 0.45), full_well_e=6000.0,
                     read_noise_e=5.0, dark_current_e_per_s=0.0, prnu=0.007, dsnu_e=0.0,
                     row_noise_e=0.0, column_fpn_e=0.0, bit_depth=10, black_level_dn=64.0,
                     base_iso=55.0, base_gain_dn_per_e=1023 / 6000,
                     source="ISETCam sensorIMX363.m (Pixel 4 / IMX363); Google Pixel 4 spec "
                            "(4.38 mm, f/1.7); τ_row estimated from 30 fps readout"),
        # Luxapose (Kuo et al., MobiCom 2014), lab11/vlc-localization lumia_1020_back.py:
        # 7712×4352, row rate 47.54 kHz, Zf = 5620 px; EXIF exposure 60 µs, ISO 100.
        # Nokia spec: f/2.2, 1.12 µm pixels, ISO 100–4000. Sensor noise: typical 1.12 µm BSI
        # values (estimates).
        # Integration window: whole rows, the request truncated (exposure_rounding="floor"), so
        # the EXIF 60 µs (2.85 rows) integrates for 2 rows = 42.07 µs. Evidence: the real photos'
        # band edges rise from 20 % to 80 % of the swing in 1.35 ± 0.02 rows (gray codes,
        # unclipped bands, 8 views; experiments/twin_luxapose.py); the twin through the same
        # sensor → ISP → JPEG rises in 1.53 rows at 60 µs and 1.36 rows at 2 rows, and 3 rows
        # ("nearest") would rise slower still. A CMOS sensor whose coarse integration time alone
        # is programmed integrates whole line periods.
        CameraPreset(name="lumia1020", **_centred(7712, 4352), fx_px=5620.0, fy_px=5620.0,
                     row_time_s=1 / 47.54e3, exposure_s=60e-6, pixel_pitch_m=1.12e-6,
                     f_number=2.2, lens_transmittance=0.9, vignetting_corner=0.8,
                     quantum_efficiency=(0.4, 0.5, 0.4), full_well_e=3500.0,
                     read_noise_e=2.5, dark_current_e_per_s=20.0, prnu=0.01, dsnu_e=0.5,
                     row_noise_e=0.5, column_fpn_e=0.3, bit_depth=10, black_level_dn=64.0,
                     base_iso=100.0, max_iso=4000.0, exposure_rounding="floor",
                     source="Luxapose, lab11/vlc-localization processing/phones/cameras/"
                            "lumia_1020_back.py; Nokia Lumia 1020 spec (f/2.2, 1.12 µm); "
                            "sensor noise: typical values (estimates); integration in whole "
                            "rows, truncated (EXIF 60 µs → 2 rows = 42.07 µs: the real photos' "
                            "band edges rise 20–80 % in 1.35 ± 0.02 rows, the twin's in 1.36 "
                            "at 2 rows and 1.53 at 60 µs)"),
        # Generic VGA webcam-class camera: 60° horizontal FoV, 30 fps frame period; 3 µm
        # pixels, f/2.0, 8-bit ADC with black level 16 (typical webcam values, estimates).
        CameraPreset(name="generic640", **_centred(640, 480), fx_px=554.26, fy_px=554.26,
                     row_time_s=1 / (30 * 480), exposure_s=1e-3, pixel_pitch_m=3.0e-6,
                     f_number=2.0, lens_transmittance=0.9, vignetting_corner=0.9,
                     quantum_efficiency=(0.4, 0.5, 0.4), full_well_e=10000.0,
                     read_noise_e=4.0, dark_current_e_per_s=50.0, prnu=0.01, dsnu_e=1.0,
                     row_noise_e=1.0, column_fpn_e=0.5, bit_depth=8, black_level_dn=16.0,
                     base_iso=100.0,
                     source="generic VGA camera: 60° horizontal FoV, 30 fps; sensor values "
                            "typical of 3 µm webcam pixels (estimates)"),
    ]
}


#: Endings of camera files that ``--camera``/:func:`get_preset` accept in place of a preset name.
CAMERA_FILE_SUFFIXES = (".toml", ".json")


def get_preset(name: str) -> CameraPreset:
    """Look up a preset by name, or load a camera file (a path ending ``.toml``/``.json``,
    :func:`load_camera`); a clear error lists the known names."""
    return _preset(name, ())


def _preset(name, chain: tuple) -> CameraPreset:
    if str(name).lower().endswith(CAMERA_FILE_SUFFIXES):
        return load_camera(name, _chain=chain)
    if name not in PRESETS:
        raise ParameterError("camera", name, "one of " + ", ".join(sorted(PRESETS))
                             + " or a camera file (.toml, .json)")
    return PRESETS[name]


def camera_file_suffix(path: Path) -> str:
    """``.toml`` or ``.json`` (lower case) for a camera file's path; anything else is refused."""
    suffix = path.suffix.lower()
    if suffix not in CAMERA_FILE_SUFFIXES:
        raise ParameterError("camera", str(path), "a camera file ending .toml or .json")
    return suffix


def load_camera(path, *, _chain: tuple = ()) -> CameraPreset:
    """A camera from a ``.toml`` or ``.json`` file (:func:`camera_from_dict`); ``name`` defaults to
    the file's stem. Unreadable files (a folder, a FIFO, a device, one over
    :data:`vlcsim.io.MAX_INPUT_BYTES`), bad values and a ``base`` chain that comes back to a file
    already in it (or passes through more than :data:`MAX_BASE_CHAIN` files) are one-line
    ``ParameterError``s."""
    import json

    from vlcsim.io import read_input_text, read_toml

    path = Path(path)
    suffix = camera_file_suffix(path)
    key = path.resolve()
    if key in _chain or len(_chain) >= MAX_BASE_CHAIN:
        names = " -> ".join(p.name for p in (*_chain, key))
        raise ParameterError("base", str(path), (
            "a preset or a camera file not already in the base chain" if key in _chain else
            f"a base chain of at most {MAX_BASE_CHAIN} camera files") + f" ({names})")
    if suffix == ".toml":
        d = read_toml(path, kind="camera")
    else:
        text = read_input_text(path, kind="camera")
        try:
            d = json.loads(text, parse_constant=_refuse_constant)
        except (json.JSONDecodeError, RecursionError) as err:
            raise ParameterError("camera", str(path), f"valid JSON ({err})") from None
        except ParameterError as err:
            raise ParameterError("camera", str(path), err.expected) from None
    if not isinstance(d, dict):
        raise ParameterError("camera", str(path), "a table of camera values")
    return camera_from_dict(d, name=path.stem, _chain=(*_chain, key))


def _refuse_constant(word: str):
    """JSON's non-standard NaN/Infinity: refused (a camera value must be a finite number)."""
    raise ParameterError("camera", word, f"finite numbers in JSON (not {word})")


def _numbers(name: str, value, count: tuple) -> list[float]:
    return check_numbers(name, value, count)


def camera_from_dict(d: dict, *, name: str | None = None, _chain: tuple = ()) -> CameraPreset:
    """A camera from a plain dict: the :class:`CameraPreset` fields, with these conveniences.

    - ``base = "<preset>"`` starts from a built-in preset (then any field may be given);
      without it ``width``, ``height``, the intrinsics, ``row_time_s`` and ``exposure_s`` are
      required and the sensor numbers take the class defaults;
    - ``size = [width, height]``;
    - OpenCV's calibration as-is: ``K`` (or ``camera_matrix``; 3×3, nested or flat) gives fx,
      fy, cx, cy, and ``dist`` (or ``dist_coeffs``; ``k1, k2, p1, p2[, k3]``, nested or flat)
      the distortion;
    - ``isp`` (a table) is kept as a dict.
    """
    d = dict(d)
    known = {f.name for f in fields(CameraPreset)}
    values = {}
    base = d.pop("base", None)
    if base is not None:
        if not isinstance(base, str):
            raise ParameterError("base", base, "a preset name or a camera file (.toml, .json)")
        values = {k: v for k, v in _preset(base, _chain).__dict__.items()
                  if k in known and k != "name"}
    if "size" in d:
        values["width"], values["height"] = check_numbers("size", d.pop("size"), 2, "integer", 1,
                                                          MAX_SIDE_PX)
    for key in ("K", "camera_matrix"):
        if key in d:
            k = _numbers(key, d.pop(key), (9,))
            if k[1] != 0 or k[3] != 0 or k[6:] != [0.0, 0.0, 1.0]:
                raise ParameterError(key, k, "a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
            values.update(fx_px=k[0], cx_px=k[2], fy_px=k[4], cy_px=k[5])
    for key in ("dist", "dist_coeffs", "distortion"):
        if key in d:
            dist = _numbers(key, d.pop(key), (4, 5))
            values["distortion"] = tuple(dist + [0.0] * (5 - len(dist)))
    unknown = sorted(set(d) - known)
    if unknown:
        raise ParameterError("camera", unknown[0], "a camera field (" + ", ".join(sorted(known))
                             + ", base, size, K, dist)")
    values.update(d)
    values["name"] = str(values.get("name") or name or "camera")
    missing = [k for k in ("width", "height", "fx_px", "fy_px", "cx_px", "cy_px", "row_time_s",
                           "exposure_s") if k not in values]
    if missing:
        raise ParameterError("camera", missing[0], "a value (or base = a preset name)")
    if values.get("isp") is not None and not isinstance(values["isp"], dict):
        raise ParameterError("isp", values["isp"], "a table of ISP settings")
    try:
        return CameraPreset(**values)
    except TypeError as err:
        raise ParameterError("camera", values["name"], f"valid camera values ({err})") from None
