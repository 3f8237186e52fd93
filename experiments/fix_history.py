"""Which commit moved the real photos' fixes: every past version's centroids, solved by today's PnP.

    .venv/bin/python experiments/fix_history.py [REV ...] [--json]

Each revision (default: every commit that changed ``vlcsim/detect/blobs.py``,
``vlcsim/detect/__init__.py``, ``vlcsim/positioning/locate.py`` or ``vlcsim/chain.py``, oldest
first, and the working tree last as ``now``) has its ``vlcsim/`` unpacked from git
(``git archive``, read-only: the repository's index, work tree and worktree list are untouched)
into a temporary folder, and a child Python runs that version's ``detect()`` on the two Luxapose
photos (candidates = the rig's tags, no background removal). The strongest detection of each LED
is then located with today's :func:`vlcsim.positioning.locate.locate` (portrait intrinsics,
today's centroid σ model on today's detections for the covariance), so only the detector's
centroids differ between rows. Per revision and photo it prints the fix (the lowest-RMS
solution; of tied exact ones the nearest today's), its move from the previous revision (mm, and
in σ of today's covariance) and each LED's centroid move (px). With ``--json`` the last line is
one JSON object.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.io import print_json, read_image  # noqa: E402
from vlcsim.positioning.locate import load_map, locate, locate_photo  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "real" / "luxapose"
MAP = ROOT / "experiments" / "luxapose_rig_map.toml"
PHOTOS = ("small_blob.jpg", "2014-02-27--18-15-03-62.jpg")
PATHS = ("vlcsim/detect/blobs.py", "vlcsim/detect/__init__.py", "vlcsim/positioning/locate.py",
         "vlcsim/chain.py")

#: Solutions whose RMS reprojection is within this of the best (px) are tied.
TIE_PX = 1e-6

#: Run in the child with the old version first on sys.path: its detections as JSON.
CHILD = r"""
import inspect, json, sys
sys.path.insert(0, sys.argv[1])
import vlcsim
assert vlcsim.__file__.startswith(sys.argv[1]), vlcsim.__file__
from vlcsim.detect import detect
from vlcsim.io import read_image
freqs = json.loads(sys.argv[2])
out = {}
for path in sys.argv[3:]:
    kw = {}
    if inspect.signature(detect).parameters["background_method"].default == "division":
        kw["background_method"] = "none"   # the early default needed a background frame
    best = {}  # vlcsim.detect.select.strongest_per_id, written out: old revisions lack it
    for d in detect(read_image(path), camera="lumia1020", candidates_hz=freqs, **kw):
        if d.led_id not in best or d.snr_db > best[d.led_id].snr_db:
            best[d.led_id] = d
    out[path] = {str(k): [float(c) for c in d.centroid_px] for k, d in best.items()}
print(json.dumps(out))
"""


REPO = [ROOT]  # the git repository the revisions are read from (--repo)


def git(*args, text: bool = True):
    return subprocess.run(["git", *args], cwd=REPO[0], check=True, capture_output=True,
                          text=text).stdout


def default_revisions() -> list[str]:
    return git("log", "--reverse", "--format=%h", "--", *PATHS).split() + ["now"]


def centroids(rev: str, photos, freqs, tmp: Path) -> dict:
    """``{photo: {led_id: (x, y)}}`` from revision ``rev``'s detector (``now``: this tree)."""
    if rev == "now":
        src = ROOT
    else:
        src = tmp / rev
        src.mkdir()
        archive = git("archive", rev, "vlcsim", text=False)
        subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    out = subprocess.run([sys.executable, "-c", CHILD, str(src), json.dumps(freqs),
                          *map(str, photos)], check=True, capture_output=True, text=True).stdout
    return {Path(k).name: v for k, v in json.loads(out.strip().splitlines()[-1]).items()}


def pick(located, position):
    """The fix: the lowest-RMS solution, or among solutions tied with it (within
    :data:`TIE_PX`, e.g. the two exact P3P solutions) the one nearest ``position``."""
    best = min(s.reprojection_rms_px for s in located.solutions)
    tied = [s for s in located.solutions if s.reprojection_rms_px <= best + TIE_PX]
    return min(tied, key=lambda s: float(np.linalg.norm(s.position_m - position)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("revisions", nargs="*", help="git revisions (default: see the module doc)")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    ap.add_argument("--repo", type=Path, default=ROOT, help="git repository (default: this one)")
    args = ap.parse_args(argv)
    REPO[0] = args.repo
    photos = [REAL / p for p in PHOTOS if (REAL / p).is_file()]
    if not photos:
        print(f"fix_history: no photos in {REAL}", file=sys.stderr)
        return 2
    leds = load_map(MAP)
    positions = {m.led_id: m.position_m for m in leds}
    camera = get_preset("lumia1020")
    today = {p.name: locate_photo(read_image(p), leds, camera) for p in photos}
    revs = args.revisions or default_revisions()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for rev in revs:
            found = centroids(rev, photos, {m.led_id: m.frequency_hz for m in leds}, Path(tmp))
            subject = "this working tree" if rev == "now" else git("log", "-1", "--format=%s",
                                                                   rev).strip()
            rows.append({"revision": rev, "subject": subject, "photos": {}})
            for name, cents in found.items():
                fix = pick(locate(list(cents.items()), positions, today[name].camera),
                           today[name].located.best.position_m)
                rows[-1]["photos"][name] = {"centroids_px": cents,
                                            "fix_m": fix.position_m.tolist(),
                                            "reprojection_rms_px": fix.reprojection_rms_px}
    for name in today:
        ref = today[name].located.best
        cov = ref.position_covariance_m2
        print(f"\n{name}: today's fix {np.round(ref.position_m, 4).tolist()} m, σ "
              f"{np.round(1e3 * ref.position_sigma_m, 2).tolist()} mm")
        print(f"{'rev':>8} {'x m':>8} {'y m':>8} {'z m':>8} {'RMS px':>7} {'Δ mm':>6} {'Δ/σ':>5}  "
              f"centroid moves from the previous row (px)  subject")
        prev = None
        for row in rows:
            p = row["photos"].get(name)
            if p is None:
                continue
            fix = np.array(p["fix_m"])
            move, nsig, cmoves = "", "", ""
            if prev is not None:
                d = fix - np.array(prev["fix_m"])
                p["fix_move_m"] = float(np.linalg.norm(d))
                p["fix_move_sigma"] = float(np.sqrt(d @ np.linalg.solve(cov, d)))
                move, nsig = f"{1e3 * p['fix_move_m']:6.2f}", f"{p['fix_move_sigma']:5.1f}"
                p["centroid_moves_px"] = {k: np.subtract(c, prev["centroids_px"][k]).tolist()
                                          for k, c in p["centroids_px"].items()
                                          if k in prev["centroids_px"]}
                cmoves = " ".join(f"{k}:{v[0]:+.1f},{v[1]:+.1f}"
                                  for k, v in sorted(p["centroid_moves_px"].items())
                                  if max(abs(v[0]), abs(v[1])) >= 0.05) or "none"
            print(f"{row['revision']:>8} {fix[0]:8.4f} {fix[1]:8.4f} {fix[2]:8.4f} "
                  f"{p['reprojection_rms_px']:7.2f} {move:>6} {nsig:>5}  {cmoves}  "
                  f"{row['subject'][:60]}")
            prev = p
    if args.json:
        print_json({"revisions": rows,
                    "today": {k: v.located.best.to_dict() for k, v in today.items()}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
