"""Camera presets: intrinsics, rolling-shutter timing and sensor parameters in one object.

Pose convention (used by every stage): a camera pose is ``world_from_camera``, a 4×4 matrix whose
columns are the camera's x (image right), y (image down) and z (optical axis, forward) axes and its
centre, in world coordinates (OpenCV's camera frame). World frame: x, y horizontal, z up (metres).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from vlcsim.errors import ParameterError, check_int
from vlcsim.timing import RollingShutter


@dataclass(frozen=True)
class CameraPreset:
    """A camera: image size, pinhole intrinsics, OpenCV distortion and rolling-shutter timing.

    Attributes are in pixels (``*_px``), seconds (``*_s``) or metres (``*_m``).
    ``distortion`` is OpenCV's ``(k1, k2, p1, p2, k3)``.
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

    def rolling_shutter(self, *, exposure_s: float | None = None, t0_s: float = 0.0
                        ) -> RollingShutter:
        """The preset's timing as a :class:`RollingShutter` (optionally another exposure)."""
        return RollingShutter(rows=self.height, columns=self.width, row_time_s=self.row_time_s,
                              exposure_s=self.exposure_s if exposure_s is None else exposure_s,
                              blanking_s=self.blanking_s, t0_s=t0_s)

    def scaled(self, width: int, height: int | None = None) -> CameraPreset:
        """The same camera binned/resampled to ``width``×``height`` pixels.

        The field of view and the frame period stay the same: focal lengths and principal point
        scale with the image, τ_row scales by ``old_rows/new_rows`` and the pixel pitch grows.
        ``height`` defaults to the value that keeps the aspect ratio. An aspect ratio that differs
        from the preset's by more than 1% is refused.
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
        return replace(self, width=width, height=height, fx_px=self.fx_px * sx,
                       fy_px=self.fy_px * sy, cx_px=(self.cx_px + 0.5) * sx - 0.5,
                       cy_px=(self.cy_px + 0.5) * sy - 0.5,
                       row_time_s=self.row_time_s / sy, pixel_pitch_m=self.pixel_pitch_m / sx)

    def to_dict(self) -> dict:
        """Plain-dict form (for metadata and ``vlcsim cameras --json``)."""
        d = asdict(self)
        d["distortion"] = list(self.distortion)
        return d


def _centred(width: int, height: int) -> dict:
    return {"width": width, "height": height, "cx_px": (width - 1) / 2, "cy_px": (height - 1) / 2}


PRESETS: dict[str, CameraPreset] = {
    p.name: p for p in [
        # Thesis §3.1/Fig. 3.2: iPhone 6 rear camera at 3264×2448, τ_row = 12.65 µs measured,
        # exposures 1/1000 s. Focal length 4.15 mm, 1.5 µm pixels (Apple spec) → 2767 px.
        CameraPreset(name="iphone6", **_centred(3264, 2448), fx_px=2767.0, fy_px=2767.0,
                     row_time_s=12.65e-6, exposure_s=1e-3, pixel_pitch_m=1.5e-6,
                     source="Li 2016 thesis §3.1 (τ_row); Apple iPhone 6 spec (4.15 mm, 1.5 µm)"),
        # Luxapose (Kuo et al., MobiCom 2014), lab11/vlc-localization lumia_1020_back.py:
        # 7712×4352, row rate 47.54 kHz, Zf = 5620 px; EXIF exposure 60 µs.
        CameraPreset(name="lumia1020", **_centred(7712, 4352), fx_px=5620.0, fy_px=5620.0,
                     row_time_s=1 / 47.54e3, exposure_s=60e-6, pixel_pitch_m=1.12e-6,
                     source="Luxapose, lab11/vlc-localization processing/phones/cameras/"
                            "lumia_1020_back.py"),
        # Generic VGA webcam-class camera: 60° horizontal FoV, 30 fps frame period.
        CameraPreset(name="generic640", **_centred(640, 480), fx_px=554.26, fy_px=554.26,
                     row_time_s=1 / (30 * 480), exposure_s=1e-3, pixel_pitch_m=3.0e-6,
                     source="generic VGA camera: 60° horizontal FoV, 30 fps"),
    ]
}


def get_preset(name: str) -> CameraPreset:
    """Look up a preset by name (a clear error lists the known names)."""
    if name not in PRESETS:
        raise ParameterError("camera", name, "one of " + ", ".join(sorted(PRESETS)))
    return PRESETS[name]
