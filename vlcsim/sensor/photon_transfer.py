"""EMVA 1288 photon transfer: recover gain, temporal dark noise, dark signal and saturation.

A flat field (photons straight onto the sensor, no lens) is imaged at increasing exposure times,
two bright and two dark frames per step, with every noise source of the camera on
(:func:`acquire`). The EMVA 1288 (release 3.1) method (:func:`emva_analysis`) then recovers the
system gain K (slope of temporal variance against mean, 0–70 % of saturation), the temporal dark
noise σ_d (dark variance extrapolated to zero exposure, minus the quantization noise 1/12 DN²,
over K), the dark current (slope of the dark mean against exposure, over K; reported as the dark
signal at the longest exposure) and the saturation capacity (the mean signal at the maximum of
the temporal variance, η·μ_p.sat). :func:`evaluate` compares them with the configured values of
the preset, the saturation point in closed form (:func:`expected_saturation_capacity_e`).

The temporal dark noise includes the row noise (a new offset per row every frame is temporal
noise, which the method cannot tell from read noise), so its configured value is
``sqrt(read_noise_e² + row_noise_e²)``.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import norm

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.sensor import expose_photons

__all__ = ["QUANTITIES", "acquire", "emva_analysis", "evaluate", "expected_saturation_capacity_e"]

#: The quantities :func:`evaluate` recovers (and ``dark_current_e_per_s``).
QUANTITIES = ("gain_dn_per_e", "read_noise_e", "dark_signal_e", "saturation_capacity_e")


def acquire(camera: CameraPreset, *, iso: float, exposures_s, photon_rate_per_s: float,
            seed: int, engine: str = "numpy") -> dict:
    """Mean and temporal variance of bright and dark frame pairs per exposure.

    Parameters
    ----------
    camera : CameraPreset
        The sensor (mono: the green channel's QE).
    iso : float
        ISO speed.
    exposures_s : array_like
        Exposure times (s).
    photon_rate_per_s : float
        Mean photons per pixel per second of the flat field.
    seed : int
        Seed of the first frame; frame ``k`` of pair ``j`` (bright 0, dark 1) at step ``i`` uses
        ``seed + 4·i + 2·j + k``.
    engine : {"numpy", "drjit"}
        The sensor implementation (:func:`vlcsim.sensor.expose_photons`).

    Returns
    -------
    dict
        Arrays per exposure: ``texp_s`` (s), ``u_p`` (photons), ``u_y``, ``u_ydark`` (DN) and
        ``s2_y``, ``s2_ydark`` (DN², half the variance of the pair's difference).
    """
    shape = (camera.height, camera.width)
    out = {k: [] for k in ("texp_s", "u_p", "u_y", "s2_y", "u_ydark", "s2_ydark")}
    for i, t in enumerate(exposures_s):
        u_p = photon_rate_per_s * t
        pairs = []
        for j, photons in enumerate((u_p, 0.0)):
            frames = [expose_photons(np.full(shape, photons, np.float32), camera=camera,
                                     exposure_s=t, iso=iso, seed=seed + 4 * i + 2 * j + k,
                                     output="raw", engine=engine).raw_dn for k in range(2)]
            pairs.append(frames)
        for key, frames in (("u_y", pairs[0]), ("u_ydark", pairs[1])):
            a, b = (f.astype(np.float64) for f in frames)
            out[key].append(0.5 * (a.mean() + b.mean()))
            out["s2_y" if key == "u_y" else "s2_ydark"].append(0.5 * np.var(a - b))
        out["texp_s"].append(t)
        out["u_p"].append(u_p)
    return {k: np.asarray(v) for k, v in out.items()}


def emva_analysis(d: dict) -> dict:
    """EMVA 1288 release 3.1 evaluation of :func:`acquire`'s data.

    Returns ``gain_dn_per_e`` (DN/e⁻), ``read_noise_e`` (temporal dark noise, e⁻),
    ``dark_current_e_per_s`` (e⁻/s) and ``saturation_capacity_e`` (e⁻).
    """
    x = d["u_y"] - d["u_ydark"]
    y = d["s2_y"] - d["s2_ydark"]
    sat = int(np.argmax(d["s2_y"]))
    fit = x <= 0.7 * x[sat]
    gain = float(np.sum(x[fit] * y[fit]) / np.sum(x[fit] ** 2))
    resp = float(np.sum(d["u_p"][fit] * x[fit]) / np.sum(d["u_p"][fit] ** 2))
    _, dark_var_0 = np.polyfit(d["texp_s"], d["s2_ydark"], 1)
    dark_mean_slope, _ = np.polyfit(d["texp_s"], d["u_ydark"], 1)
    return {"gain_dn_per_e": gain,
            "read_noise_e": float(np.sqrt(max(dark_var_0 - 1 / 12, 0.0)) / gain),
            "dark_current_e_per_s": float(dark_mean_slope / gain),
            "saturation_capacity_e": float(resp / gain * d["u_p"][sat])}


def expected_saturation_capacity_e(camera: CameraPreset, *, iso: float, dark_e: float) -> float:
    """The EMVA saturation capacity the configured sensor should show (e⁻), in closed form.

    EMVA 1288 places saturation at the maximum of the temporal variance, which a hard clip at
    ``c`` puts about 2.3 temporal σ below ``c`` (there the shrinking variance of the clipped
    pixels outweighs the growing shot noise). Per pixel the DN are Gaussian with mean
    ``K·(μ·(1+p) + dark + o) + black`` and variance ``K²·(μ·(1+p) + dark + σ_read² + σ_row²)``,
    censored at ``c = min(white, K·full_well + black)``; the PRNU ``p`` and the fixed offsets
    ``o`` (DSNU, columns) are averaged by Gauss–Hermite quadrature. Returns the μ with the
    largest mean censored variance.
    """
    k = camera.gain_dn_per_e(iso)
    clip = min(camera.white_level_dn, k * camera.full_well_e + camera.black_level_dn)
    z, w = np.polynomial.hermite_e.hermegauss(24)
    w = w / w.sum()
    p = (camera.prnu * z)[:, None, None]
    o = (np.hypot(camera.dsnu_e, camera.column_fpn_e) * z)[None, :, None]
    weight = (w[:, None] * w[None, :])[..., None]
    mu = np.linspace(0.5, 1.0, 20001) * (clip - camera.black_level_dn) / k
    signal = mu[None, None, :] * (1 + p) + dark_e
    m = k * (signal + o) + camera.black_level_dn
    s = k * np.sqrt(signal + camera.read_noise_e ** 2 + camera.row_noise_e ** 2)
    a = (clip - m) / s
    cdf, pdf = norm.cdf(a), norm.pdf(a)
    mean = m * cdf - s * pdf + clip * (1 - cdf)
    second = (m ** 2 + s ** 2) * cdf - s * pdf * (m + clip) + clip ** 2 * (1 - cdf)
    variance = np.sum(weight * (second - mean ** 2), axis=(0, 1))
    return float(mu[np.argmax(variance)])


def evaluate(*, camera_name: str = "iphone6", iso: float | None = None, size: int = 256,
             steps: int = 60, t_max_s: float = 1.0, seed: int = 1288,
             engine: str = "numpy") -> dict:
    """Acquire, evaluate, and compare with the configured values.

    Parameters
    ----------
    camera_name : str
        Preset name; its centred ``size``×``size`` crop is used.
    iso : float, optional
        Default: twice base ISO, or more until the temporal dark noise spans ≥ 1 DN (the method
        needs it well above the quantization step).
    size : int
        Crop side (pixels).
    steps : int
        Exposure steps up to ``t_max_s`` (plus 16 refined around the variance maximum).
    t_max_s : float
        Longest exposure (s); the light saturates the sensor at 80 % of it.
    seed : int
        Seed of the first frame (see :func:`acquire`).
    engine : {"numpy", "drjit"}
        The sensor implementation.

    Returns
    -------
    dict
        Each of :data:`QUANTITIES` and ``dark_current_e_per_s`` → ``{"configured", "recovered",
        "abs_error", "rel_error"}`` (``saturation_capacity_e`` also has ``clip_e``, the hard
        clip), and ``setup`` → ``{"configured": {camera, iso, pixels, exposures, t_max_s},
        "recovered": None}``.
    """
    full = get_preset(camera_name)
    camera = full.cropped(min(size, full.width), min(size, full.height))
    if iso is None:
        iso = float(max(2 * camera.base_iso, camera.base_iso / (camera.gain_at_base_iso_dn_per_e
                                                                * np.hypot(camera.read_noise_e,
                                                                           camera.row_noise_e))))
    gain = camera.gain_dn_per_e(iso)
    sat_e = camera.saturation_capacity_e(iso)
    # Light level: saturation at 80 % of the longest exposure (green channel QE: mono sensor).
    rate = sat_e / camera.quantum_efficiency[1] / (0.8 * t_max_s)
    coarse = np.linspace(t_max_s / steps, t_max_s, steps)
    d = acquire(camera, iso=iso, exposures_s=coarse, photon_rate_per_s=rate, seed=seed,
                engine=engine)
    # Refine around the coarse variance maximum (data-driven, as an operator would).
    k = int(np.argmax(d["s2_y"]))
    fine = np.linspace(coarse[max(k - 1, 0)], coarse[min(k + 1, steps - 1)], 18)[1:-1]
    exposures = np.sort(np.concatenate([coarse, fine]))
    d = acquire(camera, iso=iso, exposures_s=exposures, photon_rate_per_s=rate, seed=seed,
                engine=engine)
    ours = emva_analysis(d)
    t_sat = d["texp_s"][int(np.argmax(d["s2_y"]))]
    configured = {"gain_dn_per_e": gain,
                  "read_noise_e": float(np.hypot(camera.read_noise_e, camera.row_noise_e)),
                  "dark_signal_e": camera.dark_current_e_per_s * t_max_s,
                  "saturation_capacity_e": expected_saturation_capacity_e(
                      camera, iso=iso, dark_e=camera.dark_current_e_per_s * t_sat),
                  "dark_current_e_per_s": camera.dark_current_e_per_s}
    ours["dark_signal_e"] = ours["dark_current_e_per_s"] * t_max_s
    result = {}
    for q in (*QUANTITIES, "dark_current_e_per_s"):
        c, r = configured[q], ours[q]
        result[q] = {"configured": c, "recovered": r, "abs_error": abs(r - c),
                     "rel_error": abs(r - c) / c if c else None}
    result["saturation_capacity_e"]["clip_e"] = sat_e
    result["setup"] = {"configured": {"camera": camera.name, "iso": iso, "pixels": camera.width
                                      * camera.height, "exposures": len(exposures),
                                      "t_max_s": t_max_s}, "recovered": None}
    return result
