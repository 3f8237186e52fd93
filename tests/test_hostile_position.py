"""Hostile input to ``vlcsim position``: every class ends in one line on stderr naming the
parameter (``name=value: expected …``), exit status 2, nothing on stdout and nothing written,
before any work is done."""

from __future__ import annotations

import tracemalloc

import pytest

from vlcsim import cli
from vlcsim.errors import ParameterError
from vlcsim.positioning import montecarlo as mc

CASES = [
    # sizes past the memory bound (a memory error after minutes before)
    (["--trials", "1e9"], "trials="),
    (["--trials", "1000000000"], "trials="),
    (["--duration-s", "1e12"], "duration_s="),
    # not integers / not finite / out of range
    (["--trials", "2.5"], "trials="),
    (["--trials", "0"], "trials="),
    (["--trials", "nan"], "trials="),
    (["--trials", "abc"], "argument --trials: invalid integer value"),
    (["--duration-s", "inf"], "duration_s="),
    (["--duration-s", "-5"], "duration_s="),
    (["--duration-s", "0.05"], "duration_s="),   # less than one frame interval
    (["--seed", "-1"], "seed="),
    # σ that overflow (a traceback before) or make P0 / S singular
    (["--pixel-sigma-px", "1e300"], "pixel_sigma_px="),
    (["--pixel-sigma-px", "nan"], "pixel_sigma_px="),
    (["--pixel-sigma-px", "0"], "pixel_sigma_px="),
    (["--pixel-sigma-px", "-1e-3"], "pixel_sigma_px="),
    (["--sigma-position0-m", "0"], "sigma_position0_m="),
    (["--sigma-position0-m", "1e300"], "sigma_position0_m="),
    (["--sigma-angle0-rad", "0"], "sigma_angle0_rad="),
    (["--sigma-angle0-rad", "10"], "sigma_angle0_rad="),
    # LED layouts
    (["--leds", "1e300,0,1"], "led_positions_m="),
    (["--leds", "nan,0,2.8"], "led_positions_m="),
    (["--leds", "a,b"], "--leds="),
    (["--leds", "0,0"], "--leds="),
    (["--leds", ""], "--leds="),
    (["--camera", "nope"], "camera="),
]


@pytest.mark.parametrize("extra, name", CASES, ids=lambda c: " ".join(c) if isinstance(c, list)
                         else c)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(extra, name, tmp_path, monkeypatch,
                                                        capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(mc, "run_monte_carlo", _must_not_run)
    assert _main(["position", "--trials", "2", "--duration-s", "2", *extra, "--plots", "out",
                  "--json"]) == 2
    out, err = capsys.readouterr()
    line, = err.splitlines()
    assert line.startswith("vlcsim position: error: ") and name in line, line
    assert out == "" and not any(tmp_path.iterdir())


def test_plots_target_that_is_a_file_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    (tmp_path / "f").write_text("keep")
    monkeypatch.setattr(mc, "run_monte_carlo", _must_not_run)
    for target in ("f", "f/sub/deeper"):
        assert cli.main(["position", "--trials", "1", "--duration-s", "1",
                         "--plots", str(tmp_path / target)]) == 2
        line, = capsys.readouterr().err.splitlines()
        assert line == (f"vlcsim position: error: plots={str(tmp_path / target)!r}: expected a "
                        f"folder ({tmp_path / 'f'} is a file)")
    assert (tmp_path / "f").read_text() == "keep"


def test_memory_message_gives_the_largest_allowed_size():
    with pytest.raises(ParameterError) as err:
        mc.MonteCarloConfig(trials=10**9, duration_s=120.0)
    allowed = int(str(err.value).split("[1, ")[1].split("]")[0])
    assert mc.MonteCarloConfig(trials=allowed, duration_s=120.0).estimated_bytes \
        <= mc.MEMORY_LIMIT_BYTES < mc.MonteCarloConfig(trials=1, duration_s=120.0).estimated_bytes \
        * (allowed + 1)


@pytest.mark.slow
@pytest.mark.parametrize("trials, duration_s, leds", [(20, 10.0, 1), (4, 40.0, 1), (20, 10.0, 9)])
def test_memory_estimate_bounds_the_measured_peak(trials, duration_s, leds):
    """The estimate is an upper bound of the traced peak, and not a loose one (measured 0.7×)."""
    cfg = mc.MonteCarloConfig(trials=trials, duration_s=duration_s, blocked_s=(),
                              led_positions_m=tuple((0.3 * i, 0.0, 2.8) for i in range(leds)))
    tracemalloc.start()
    try:
        mc.run_monte_carlo(cfg)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert 0.4 * cfg.estimated_bytes < peak <= cfg.estimated_bytes


def _must_not_run(*args, **kwargs):
    raise AssertionError("the Monte Carlo started despite bad input")


def _main(argv) -> int:
    """``cli.main``'s status, also for argparse's own errors (which exit)."""
    try:
        return cli.main(argv)
    except SystemExit as end:
        return end.code


def test_read_only_plots_folder_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    """As root every folder is writable, so the permission answer is the one os.access gives."""
    from vlcsim import io

    monkeypatch.setattr(mc, "run_monte_carlo", _must_not_run)
    monkeypatch.setattr(io.os, "access", lambda path, mode: path != tmp_path)
    assert cli.main(["position", "--trials", "1", "--duration-s", "1",
                     "--plots", str(tmp_path / "new" / "plots")]) == 2
    line, = capsys.readouterr().err.splitlines()
    assert line.endswith(f"expected a writable folder ({tmp_path} is read-only)"), line
    assert not any(tmp_path.iterdir())
