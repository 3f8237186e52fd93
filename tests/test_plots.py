"""Sweep plots: heatmaps with the detection-threshold contour, the frequency response with the
sampled model, and errors (never silent skips) for broken metadata."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from vlcsim.errors import ParameterError
from vlcsim.plots import SNR_CONTOUR_DB, checked_metrics, plot_result


def _result():
    f = np.array([200.0, 400.0, 600.0, 800.0])
    t = np.array([1e-4, 1e-3, 4e-3])
    model = 1.27 * np.abs(np.sinc(np.outer(f, t)))
    snr = 10 + 30 * model
    coords = {"frequency_hz": ("frequency_hz", f, {"units": "Hz"}),
              "exposure_s": ("exposure_s", t, {"units": "s"})}
    data = {"snr_db": (("frequency_hz", "exposure_s"), snr, {"units": "dB"}),
            "contrast": (("frequency_hz", "exposure_s"), model * 0.98, {"units": "1"}),
            "contrast_model": (("frequency_hz", "exposure_s"), model, {"units": "1"})}
    return xr.Dataset(data, coords=coords, attrs={
        "title": "t", "metrics": ["snr_db", "contrast", "contrast_model"],
        "camera": {"exposure_s": 1e-3}, "format": "vlcsim-sweep"})


def test_heatmaps_and_frequency_response(tmp_path):
    from vlcsim.detect.spectrum import SNR_THRESHOLD_DB
    from vlcsim.io import read_image

    assert SNR_CONTOUR_DB == SNR_THRESHOLD_DB
    paths = plot_result(_result(), tmp_path, prefix="t")
    assert sorted(p.name for p in paths) == ["t_contrast_heatmap.png", "t_contrast_model_heatmap.png",
                                            "t_frequency_response.png", "t_snr_db_heatmap.png"]
    assert read_image(tmp_path / "t_snr_db_heatmap.png").shape[:2] == (480, 640)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)


@pytest.mark.parametrize("breakage, name", [
    (lambda ds: ds.attrs.update(metrics="snr_db"), "result.attrs.metrics"),
    (lambda ds: ds.attrs.update(metrics=["snr_db", "gone"]), "result.gone"),
    (lambda ds: ds["snr_db"].attrs.pop("units"), "result.snr_db.units"),
    (lambda ds: ds.__setitem__("contrast", ds["contrast"].isel(exposure_s=0)), "result.contrast"),
])
def test_broken_metadata_is_an_error(tmp_path, breakage, name):
    ds = _result()
    breakage(ds)
    with pytest.raises(ParameterError) as err:
        plot_result(ds, tmp_path / "png")
    assert err.value.name == name
    assert not (tmp_path / "png").exists()
    assert checked_metrics(_result()) == ["snr_db", "contrast", "contrast_model"]


def test_foreign_or_missing_store(tmp_path):
    import zarr

    zarr.open_group(str(tmp_path / "f.zarr"), mode="w")
    for path in (tmp_path / "f.zarr", tmp_path / "missing.zarr"):
        with pytest.raises(ParameterError, match="result"):
            plot_result(path, tmp_path / "png")
