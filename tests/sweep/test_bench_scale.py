"""vlcsim.sweep.scale (experiments/bench_scale.py's logic) at 10³ points: a store of few files,
and a sweep SIGKILLed at 50% resumes to chunk files byte-identical with the uninterrupted run's."""

from __future__ import annotations

import pytest

from vlcsim.sweep import scale as bench


@pytest.mark.slow
def test_thousand_points_few_files_and_identical_resume(tmp_path):
    ref = tmp_path / "ref.zarr"
    run = bench.run_child("sweep", 1000, ref, "--chunk-points", "200")
    files, _ = bench.store_files(ref)
    # Shape (2 poses, 10 exposures, 50 seeds) in chunks of (1, 4, 50) points: 6 chunk files per
    # variable (3 metrics, seed, done), one per coordinate, and the metadata; not 1000 × 5.
    chunks = [k for k in bench.data_files(ref) if k.split("/")[0] in
              ("detected", "snr_db", "contrast", "noise_seed", "done")]
    assert len(chunks) == 5 * 6 and files <= 30 + 6 + 20
    assert run["rss_mib"] > 0
    resume = bench.killed_and_resumed(1000, ref, tmp_path, "--chunk-points", "200")
    assert 500 <= resume["killed_at"] < 1000 and resume["identical"]
