"""vlcsim as an installed product: the wheel and the sdist carry every bundled scene, the texture
and the demo's sweep config; the wheel installed into a fresh environment lists the scenes from an
empty folder and prints its version; the bundled textures fall back to the user's cache where the
package is read-only; ``--help`` is plain text with an example for every command; Ctrl-C and a
closed stdout end in one line or none.

The fresh environment is ``python -m venv --without-pip`` plus one ``.pth`` line naming this
interpreter's site-packages, so the dependencies (Mitsuba, Dr.Jit, …) come from the environment
running the tests and nothing is downloaded. (``--system-site-packages`` would give the base
interpreter's packages, not this venv's.) That line adds the folder to ``sys.path`` without running
its ``.pth`` files, so the checkout's editable install stays out: the test asserts that the
``vlcsim`` imported there is the wheel's.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import signal
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

import vlcsim
from vlcsim import cli
from vlcsim.scene import SCENES_DIR, TEXTURES_DIR, bundled_scenes
from vlcsim.textures import WALLPAPER_FILE, ensure_textures

ROOT = Path(__file__).resolve().parent.parent
#: reST markup that must not reach ``--help``.
MARKUP = ("``", ":mod:", ":func:", ":class:", ":data:", ":meth:")


def bundled_files() -> set[str]:
    """Every data file the package reads, relative to the project root."""
    return ({f"vlcsim/data/scenes/{name}.xml" for name in bundled_scenes()}
            | {f"vlcsim/data/scenes/textures/{WALLPAPER_FILE}", "vlcsim/data/example_sweep.toml"})


def clean_env() -> dict:
    """The environment without the variables that would let the checkout leak in."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}


# --------------------------------------------------------------------------- wheel and sdist
@pytest.fixture(scope="module")
def dists(tmp_path_factory) -> dict[str, Path]:
    ensure_textures(TEXTURES_DIR)  # generated on first use (gitignored): the build ships it
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out),
                        str(ROOT)], capture_output=True, text=True, timeout=600, env=clean_env())
    assert r.returncode == 0, ("python -m build failed (pip install -e '.[test]' installs build "
                               "and setuptools>=77):\n" + r.stdout[-2000:] + r.stderr[-2000:])
    (wheel,) = out.glob("vlcsim-*.whl")
    (sdist,) = out.glob("vlcsim-*.tar.gz")
    return {"wheel": wheel, "sdist": sdist}


@pytest.mark.slow
def test_wheel_and_sdist_carry_every_bundled_file(dists):
    expected = bundled_files()
    assert len(expected) >= 8  # six scenes at least, the texture, the demo's config
    wheel = set(zipfile.ZipFile(dists["wheel"]).namelist())
    assert expected <= wheel, sorted(expected - wheel)
    with tarfile.open(dists["sdist"]) as tar:
        sdist = {name.split("/", 1)[1] for name in tar.getnames() if "/" in name}
    assert expected <= sdist, sorted(expected - sdist)
    assert f"vlcsim-{vlcsim.__version__}.dist-info/entry_points.txt" in wheel


# --------------------------------------------------------------------------- installed wheel
@pytest.fixture(scope="module")
def installed(dists, tmp_path_factory) -> Path:
    """A fresh environment with the wheel installed; its folder."""
    env = tmp_path_factory.mktemp("venv") / "env"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env)], check=True,
                   timeout=300)
    python = env / "bin" / "python"
    purelib = subprocess.run([str(python), "-c", "import sysconfig; "
                              "print(sysconfig.get_paths()['purelib'])"], capture_output=True,
                             text=True, check=True).stdout.strip()
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(purelib) / "vlcsim_test_dependencies.pth").write_text("\n".join(sorted(deps)) + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install",
                        "--no-deps", "--no-index", "--quiet", str(dists["wheel"])],
                       capture_output=True, text=True, timeout=600, env=clean_env())
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return env


def run_installed(env: Path, *args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(env / "bin" / args[0]), *args[1:]], cwd=cwd, capture_output=True,
                          text=True, timeout=300, env=clean_env())


@pytest.mark.slow
def test_installed_wheel_runs_outside_the_checkout(installed, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    r = run_installed(installed, "python", "-c", "import importlib.metadata as m, vlcsim; "
                      "print(vlcsim.__file__); print(m.version('vlcsim'))", cwd=empty)
    assert r.returncode == 0, r.stderr
    where, version = r.stdout.split()
    assert Path(where).resolve().is_relative_to(installed.resolve()), where  # not the checkout's
    assert version == vlcsim.__version__

    r = run_installed(installed, "vlcsim", "scenes", "--json", cwd=empty)
    assert r.returncode == 0, r.stderr
    listed = {s["name"]: Path(s["path"]) for s in json.loads(r.stdout)}
    assert set(listed) == set(bundled_scenes())
    assert all(p.resolve().is_relative_to(installed.resolve()) and p.is_file()
               for p in listed.values()), listed
    assert not any(empty.iterdir())  # nothing written into the working folder

    r = run_installed(installed, "vlcsim", "--version", cwd=empty)
    assert (r.returncode, r.stdout) == (0, f"vlcsim {vlcsim.__version__}\n")
    r = run_installed(installed, "vlcsim", "--help", cwd=empty)
    assert r.returncode == 0 and "usage: vlcsim" in r.stdout
    assert not any(m in r.stdout for m in MARKUP), r.stdout


# --------------------------------------------------------------------------- textures
def test_textures_go_to_the_user_cache_when_the_package_is_read_only(tmp_path, monkeypatch):
    """A copy of the bundled scenes without their texture, in a folder that refuses writes: the
    texture is made in $XDG_CACHE_HOME/vlcsim/scenes/textures and the wall scene loads with it."""
    from vlcsim import scene as scene_module
    from vlcsim.camera import get_preset

    scenes = tmp_path / "package" / "scenes"
    shutil.copytree(SCENES_DIR, scenes, ignore=shutil.ignore_patterns("*.png"))
    monkeypatch.setattr(scene_module, "SCENES_DIR", scenes)
    monkeypatch.setattr(scene_module, "TEXTURES_DIR", scenes / "textures")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))

    def read_only_package(directory):
        if Path(directory).is_relative_to(scenes):
            raise PermissionError(13, "Permission denied", str(directory))
        ensure_textures(directory)

    monkeypatch.setattr(scene_module, "ensure_textures", read_only_package)
    cache = tmp_path / "cache" / "vlcsim" / "scenes"
    assert scene_module.bundled_textures() == cache
    assert (cache / "textures" / WALLPAPER_FILE).is_file()
    assert not (scenes / "textures" / WALLPAPER_FILE).exists()
    loaded = scene_module.load_scene("wall", camera=get_preset("iphone6").scaled(32), spp=1)
    assert loaded.path == scenes / "wall.xml"


# --------------------------------------------------------------------------- help and version
def subcommands() -> dict:
    action = next(a for a in cli.build_parser()._actions if a.dest == "command")
    return action.choices


def test_top_level_help_is_plain_text_with_examples():
    text = cli.build_parser().format_help()
    assert not any(m in text for m in MARKUP), text
    assert "examples:" in text and "\n  vlcsim demo" in text
    assert all(name in text for name in subcommands())


@pytest.mark.parametrize("name", sorted(subcommands()))
def test_every_command_has_plain_help_and_an_example(name):
    parser = subcommands()[name]
    text = parser.format_help()
    assert not any(m in text for m in MARKUP), text
    assert parser.description and parser.epilog, f"vlcsim {name}: no description or epilog"
    assert parser.epilog.startswith(("example:", "examples:")), parser.epilog
    assert f"\n  vlcsim {name} " in "\n" + parser.epilog.split("\n", 1)[1], parser.epilog


def test_version_is_the_installed_distributions(capsys, monkeypatch):
    with pytest.raises(SystemExit) as done:
        cli.main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == f"vlcsim {importlib.metadata.version('vlcsim')}\n"

    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    assert cli.version() == vlcsim.__version__


# --------------------------------------------------------------------------- Ctrl-C, closed stdout
#: Runs ``vlcsim scenes`` with SIGINT sent to itself at one moment (Python raises the
#: KeyboardInterrupt at the next bytecode, as for a Ctrl-C): deterministic, unlike a timed kill.
INTERRUPT_AT = """
import os, signal, sys
from vlcsim import cli

def interrupt(fn):
    def wrapped(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        return fn(*args, **kwargs)
    return wrapped

moment = sys.argv[1]
if moment == "start-up":          # while the subcommands are imported
    cli.build_parser = interrupt(cli.build_parser)
elif moment == "command":         # while the command runs
    import vlcsim.commands.scenes as scenes
    scenes.scene_table = interrupt(scenes.scene_table)
elif moment == "twice":           # a second Ctrl-C while the first one is cleaned up
    cli.build_parser = interrupt(cli.build_parser)
    cli._quiet_shutdown = interrupt(cli._quiet_shutdown)
sys.exit(cli.main(["scenes"]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("moment, line", [("start-up", "vlcsim: interrupted"),
                                          ("command", "vlcsim scenes: interrupted")])
def test_ctrl_c_is_one_line_and_exit_130(moment, line):
    r = subprocess.run([sys.executable, "-c", INTERRUPT_AT, moment], capture_output=True,
                       text=True, timeout=120)
    assert (r.returncode, r.stderr) == (130, line + "\n"), r.stderr
    assert r.stdout == ""


def test_a_second_ctrl_c_ends_the_process_at_once_and_quietly():
    r = subprocess.run([sys.executable, "-c", INTERRUPT_AT, "twice"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == -signal.SIGINT  # the default action: the shell reports 130
    assert r.stderr == "vlcsim: interrupted\n"


@pytest.mark.slow
@pytest.mark.parametrize("unbuffered", [False, True])
@pytest.mark.parametrize("argv", [["scenes", "--json"], ["--help"], ["--version"]])
def test_closed_stdout_exits_quietly(argv, unbuffered):
    """The reader is gone before the first write (`vlcsim scenes --json | head -0`): status 1
    (argparse's help under PYTHONUNBUFFERED=1 drops the failed write itself: status 0)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    p = subprocess.Popen([sys.executable, "-m", "vlcsim.cli", *argv], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env={**env, "PYTHONUNBUFFERED": "1"} if unbuffered
                         else env)
    p.stdout.close()
    err = p.stderr.read().decode()
    status = p.wait(timeout=120)
    assert err == "" and status in ((0, 1) if unbuffered and argv[0].startswith("--") else (1,))


@pytest.mark.slow
def test_pipe_into_head_is_quiet():
    r = subprocess.run(["bash", "-c", f'"{sys.executable}" -m vlcsim.cli scenes --json | head -c1; '
                        'echo " ${PIPESTATUS[0]}"'], capture_output=True, text=True, timeout=120)
    first, status = r.stdout.split()
    assert first == "[" and status in ("0", "1") and r.stderr == "", r
