import subprocess
import sys

import pytest

from vlcsim import variant


def test_llvm_major_from_file_names():
    assert variant.llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM-19.so") == 19
    assert variant.llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1") == 19
    assert variant.llvm_major("libLLVM-15.so.1") == 15
    assert variant.llvm_major("libc.so.6") is None


def test_missing_llvm_is_a_clear_error_not_an_abort(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(variant, "find_libllvm", lambda: None)
    with pytest.raises(variant.VariantError, match="apt-get install -y libllvm19"):
        variant._prepare_llvm()


def test_old_llvm_given_by_the_user_is_refused(monkeypatch, tmp_path):
    old = tmp_path / "libLLVM-15.so.1"
    old.write_bytes(b"")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(old))
    with pytest.raises(variant.VariantError, match="older than LLVM 16"):
        variant._prepare_llvm()


def test_env_variant_wins_and_bad_names_are_refused():
    code = "from vlcsim.variant import mitsuba; print(mitsuba().variant())"
    ok = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                        env={"VLCSIM_VARIANT": "llvm_ad_mono", "PATH": ""})
    assert ok.stdout.strip() == "llvm_ad_mono", ok.stderr
    bad = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"VLCSIM_VARIANT": "nonsense_rgb", "PATH": ""})
    assert bad.returncode != 0 and "VLCSIM_VARIANT='nonsense_rgb'" in bad.stderr


@pytest.mark.slow
@pytest.mark.parametrize("env", [{"VLCSIM_VARIANT": "scalar_rgb"},
                                 {"DRJIT_LIBLLVM_PATH": "/nonexistent/libLLVM-19.so"}])
def test_cli_variant_problems_are_one_line_exit_2(tmp_path, env):
    import os

    out = tmp_path / "v.exr"
    r = subprocess.run([sys.executable, "-m", "vlcsim.cli", "render", "wall_plain", "--out",
                        str(out), "--width", "80"], capture_output=True, text=True,
                       env={**os.environ, **env})
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def test_choosing_the_variant_imports_no_later_stage():
    """variant is infrastructure: it sets Mitsuba up and registers nothing (the scene loader
    registers vlcsim's plugins)."""
    import os

    code = ("import sys; from vlcsim.variant import mitsuba; mitsuba(); "
            "print(sorted(m for m in sys.modules if m.startswith('vlcsim.')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ})
    assert r.returncode == 0, r.stderr
    assert "vlcsim.plugins" not in r.stdout and "vlcsim.scene" not in r.stdout
