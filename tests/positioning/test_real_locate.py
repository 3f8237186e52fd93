"""The real rig photos' fixes held (Lumia 1020, Luxapose rig; skipped when the photos are absent).

The recorded fixes are `vlcsim locate`'s on the current detector (docs/positioning.md, "What
moved the real photos' fixes"): a change that moves one by more than its own σ per axis fails
here, and the history of such moves is `experiments/fix_history.py`.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from vlcsim.cli import main

ROOT = Path(__file__).resolve().parents[2]
RIG_MAP = ROOT / "experiments" / "luxapose_rig_map.toml"
REAL = ROOT.parent / "shared" / "real" / "luxapose"
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason="real photos not available")

#: The fixes (m) measured with the current detector; the portrait (three LEDs) has two exact P3P
#: solutions, both recorded (without gravity their order is a tie at 0 px).
RECORDED = {
    "small_blob.jpg": [(0.716292, 0.722780, 1.771341)],
    "2014-02-27--18-15-03-62.jpg": [(0.746997, -0.505353, 0.236323),
                                    (-0.931907, -0.775425, 0.438892)],
}

#: The approximate camera positions of ../shared/real/luxapose/README.md (given to the cm).
README = {"small_blob.jpg": (0.72, 0.72, 1.77), "2014-02-27--18-15-03-62.jpg": (0.74, -0.49, 0.23)}


def _locate(name, capsys) -> dict:
    assert main(["locate", str(REAL / name), "--camera", "lumia1020", "--map", str(RIG_MAP),
                 "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _nearest(out, position):
    return min(out["solutions"], key=lambda s: np.linalg.norm(np.subtract(s["position_m"],
                                                                          position)))


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(RECORDED))
def test_the_real_fixes_hold_within_their_sigma(name, capsys):
    out = _locate(name, capsys)
    for sol in [out, *out["solutions"]]:
        cov = np.array(sol["position_covariance_m2"], dtype=float)
        assert cov.shape == (3, 3) and np.all(np.isfinite(cov))
        np.testing.assert_allclose(cov, cov.T, rtol=0, atol=1e-12 * np.abs(cov).max())
        assert np.linalg.eigvalsh(cov).min() >= -1e-9 * np.abs(cov).max()
        np.testing.assert_allclose(sol["position_sigma_m"], np.sqrt(np.diag(cov)), rtol=1e-12)
        assert set(sol["centroid_sigma_px"]) == {d["id"] for d in out["leds"]}
    assert all(len(d["centroid_sigma_px"]) == 2 and min(d["centroid_sigma_px"]) > 0
               for d in out["leds"])
    assert len(out["solutions"]) == len(RECORDED[name])
    for recorded in RECORDED[name]:
        sol = _nearest(out, recorded)
        # Held within the centroids' own σ (the covariance before its χ² scaling), so that a
        # change of the detector that moves a fix by more than that is seen.
        own = np.array(sol["position_sigma_m"]) / np.sqrt(sol["covariance_scale"])
        assert np.all(np.abs(np.subtract(sol["position_m"], recorded)) <= own), (
            sol["position_m"], recorded)
    assert out["position_m"] in [s["position_m"] for s in out["solutions"]]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(README))
def test_the_readme_positions_lie_within_three_sigma(name, capsys):
    """Within 3σ of the fix nearest them: the small_blob fix's residuals (18 px RMS, χ² ≈ 7000
    for 4 dof) scale its covariance to σ of a few cm; the portrait's exact P3P solution keeps
    the centroids' σ (2.0–2.6 cm)."""
    out = _locate(name, capsys)
    sol = _nearest(out, README[name])
    off = np.abs(np.subtract(sol["position_m"], README[name]))
    assert np.all(off <= 3 * np.array(sol["position_sigma_m"])), off
    if name == "small_blob.jpg":
        assert sol["covariance_scale"] > 100 and sol["reprojection_dof"] == 4
