"""Shared sweep fixtures: a small wall_plain config and its serial run (rendered once per session)."""

from __future__ import annotations

import copy

import pytest

from vlcsim.sweep import config_from_dict, run_sweep

BASE = {
    "sweep": {"name": "t", "scene": "wall_plain", "camera": "generic640", "width": 80,
              "height": 60, "led": "tag", "seed": 5,
              "metrics": ["detected", "snr_db", "contrast", "contrast_radiance",
                          "contrast_model", "saturated_fraction"]},
    "fixed": {"spp": 4, "iso": 100},
    "axes": {"frequency_hz": [300.0, 500.0, 700.0], "exposure_s": [1e-4, 2e-3]},
    "detect": {"roi": "frame"},
}


def _raw_config(**changes) -> dict:
    """BASE with whole tables replaced."""
    raw = copy.deepcopy(BASE)
    for table, values in changes.items():
        raw[table] = values
    return raw


def _make(**changes):
    """BASE with table entries updated, validated."""
    raw = copy.deepcopy(BASE)
    for table, values in changes.items():
        raw.setdefault(table, {}).update(values)
    return config_from_dict(raw)


@pytest.fixture(scope="session")
def make():
    """``make(table={key: value})``: BASE with entries updated, validated."""
    return _make


@pytest.fixture(scope="session")
def raw_config():
    """``raw_config(table={...})``: BASE with whole tables replaced (not validated)."""
    return _raw_config


@pytest.fixture(scope="session")
def assert_same():
    """Identical Datasets but for the git revision."""
    return _assert_same


@pytest.fixture(scope="session")
def config():
    return _make()


@pytest.fixture(scope="session")
def serial(config, tmp_path_factory):
    path = tmp_path_factory.mktemp("serial") / "serial.zarr"
    return run_sweep(config, path, workers=0, progress=False).load()


def _assert_same(a, b):
    """Identical values, coordinates and attributes; the git revision is left out because other
    commits may land in this checkout while the tests run."""
    import xarray as xr

    a, b = a.copy(), b.copy()
    a.attrs.pop("git_revision", None), b.attrs.pop("git_revision", None)
    xr.testing.assert_identical(a, b)
