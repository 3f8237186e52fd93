"""What a population's views see, from its draws alone (no render): the distances of the tags in
view, how many frames have a tag 8-15 m away, and how often foreign lights, openings (windows,
lit doorways) and textured bright surfaces are in view, by room kind and view aim; for the
surfaces in view, how many put a line in the row profile at one of the room's tag channels.

    python experiments/population_audit.py [CONFIG.toml] [--rooms N] [--json]

CONFIG defaults to experiments/population_default.toml (``builtin``: the generator's built-in
defaults); ``--rooms`` overrides the config's room count (its views per room are kept). An object
is in view where its centre projects into the frame in front of the camera and no box hides it
(vlcsim.population.rooms.objects_in_view); a tag likewise (its luminaire's centre). A surface
is "in band" where a fundamental of its pattern puts a line inside a channel's band of the plan
(``channel_hz``), and a hazard where that wave also varies little along a row across the whole
surface (row cycles x its width in the frame < 0.5: a row profile over it does not average the
line away). With --json the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
FAR_M = (8.0, 15.0)
#: A wave whose phase turns less than this many cycles along a row across the surface's width
#: in the frame survives the row profile's average.
ACROSS_CYCLES = 0.5


def tags_in_view(room, pose, camera) -> list[float]:
    """Distances (m) of the room's tags whose centre is in the frame, in front, not hidden."""
    from vlcsim.population.rooms import _hidden_by_box

    cam_from_world = np.linalg.inv(pose)
    out = []
    for e in room.emitters:
        if e.role != "tag":
            continue
        c = cam_from_world[:3, :3] @ np.asarray(e.centre_m) + cam_from_world[:3, 3]
        if c[2] <= 0:
            continue
        x, y = camera.fx_px * c[0] / c[2] + camera.cx_px, camera.fy_px * c[1] / c[2] + camera.cy_px
        if -0.5 <= x < camera.width - 0.5 and -0.5 <= y < camera.height - 0.5 and \
                not _hidden_by_box(room, pose[:3, 3], e.centre_m):
            out.append(float(np.linalg.norm(np.asarray(e.centre_m) - pose[:3, 3])))
    return out


def hazard(obj: dict, room, *, level: bool = True) -> bool:
    """A surface whose pattern's line falls in a tag channel's band (and, ``level``, survives a
    row mean across the surface's width in the frame)."""
    if obj["class"] != "surface" or obj["bbox_px"] is None:
        return False
    width = obj["bbox_px"][2] - obj["bbox_px"][0]
    return any((not level or abs(w["row_cycles_per_px"]) * width < ACROSS_CYCLES) and any(
        lo <= w["hz"] <= hi for lo, hi in room.channel_hz.values()) for w in obj["waves"])


def audit(config) -> dict:
    from vlcsim.population.rooms import draw_room, draw_views, objects_in_view

    frames, distances = [], []
    for index in range(config.rooms):
        room = draw_room(config, index)
        camera = room.camera_preset()
        for view in draw_views(config, room):
            pose = np.asarray(view.world_from_camera, np.float64)
            objects = [o for o in objects_in_view(room, pose, camera) if o["in_view"]]
            d = tags_in_view(room, pose, camera)
            distances += d
            frames.append({"kind": room.kind, "aim": view.aim,
                           "tags": len(d), "far": any(FAR_M[0] <= x <= FAR_M[1] for x in d),
                           "count": len(objects),
                           **{c: sum(o["class"] == c for o in objects)
                              for c in ("light", "opening", "surface")},
                           "in_band": sum(hazard(o, room, level=False) for o in objects),
                           "hazards": sum(hazard(o, room) for o in objects)})
    return summary(frames, distances)


def summary(frames: list[dict], distances: list[float]) -> dict:
    t = np.asarray(distances)
    n = len(frames)

    def share(key, subset=frames):
        return sum(bool(f[key]) for f in subset) / len(subset) if subset else None

    groups = defaultdict(list)
    for f in frames:
        groups[("kind", f["kind"])].append(f)
        groups[("aim", f["aim"])].append(f)
    return {
        "frames": n, "tags_in_view": int(t.size),
        "tag_distance_m": {"p10": float(np.percentile(t, 10)), "median": float(np.median(t)),
                           "p90": float(np.percentile(t, 90))} if t.size else None,
        "tags_8_15_m": int(((t >= FAR_M[0]) & (t <= FAR_M[1])).sum()),
        "share_frames_with_a_tag": share("tags"), "share_frames_with_a_tag_8_15_m": share("far"),
        "share_frames_with_a_light": share("light"), "share_frames_with_an_opening": share("opening"),
        "share_frames_with_a_surface": share("surface"), "share_frames_with_any": share("count"),
        "foreign_count_mean": float(np.mean([f["count"] for f in frames])) if n else None,
        "foreign_count_histogram": dict(sorted(Counter(min(f["count"], 3) for f in frames).items())),
        "surfaces_in_view": int(sum(f["surface"] for f in frames)),
        "surfaces_in_band": int(sum(f["in_band"] for f in frames)),
        "surface_hazards_in_view": int(sum(f["hazards"] for f in frames)),
        "share_frames_with_a_surface_in_band": share("in_band"),
        "share_frames_with_a_hazard": share("hazards"),
        "by": {f"{k}={v}": {"frames": len(g), "tag_8_15_m": share("far", g),
                            "light": share("light", g), "opening": share("opening", g),
                            "surface": share("surface", g), "any": share("count", g)}
               for (k, v), g in sorted(groups.items())},
    }


def main(argv=None) -> int:
    from vlcsim.population.config import load_population_config, population_config_from_dict

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "population_default.toml"))
    ap.add_argument("--rooms", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    config = population_config_from_dict({"generator": {}}) if args.config == "builtin" else \
        load_population_config(args.config)
    if args.rooms is not None:
        raw = json.loads(json.dumps(config.raw))
        raw.setdefault("generator", {})["rooms"] = args.rooms
        config = population_config_from_dict(raw)
    s = audit(config)
    out = sys.stderr if args.json else sys.stdout
    d = s["tag_distance_m"] or {}
    print(f"{config.name}: {config.rooms} rooms, {s['frames']} views, {s['tags_in_view']} tags in "
          f"view (distance p10/median/p90 {d.get('p10', float('nan')):.1f} / "
          f"{d.get('median', float('nan')):.1f} / {d.get('p90', float('nan')):.1f} m), "
          f"{s['tags_8_15_m']} at 8-15 m", file=out)
    print(f"{'views':<22}{'n':>6}{'tag 8-15 m':>12}{'light':>8}{'opening':>9}{'surface':>9}"
          f"{'any':>7}", file=out)
    rows = {"all": {"frames": s["frames"], "tag_8_15_m": s["share_frames_with_a_tag_8_15_m"],
                    "light": s["share_frames_with_a_light"],
                    "opening": s["share_frames_with_an_opening"],
                    "surface": s["share_frames_with_a_surface"],
                    "any": s["share_frames_with_any"]}} | s["by"]
    for name, r in rows.items():
        print(f"{name:<22}{r['frames']:>6}" + "".join(
            f"{r[k]:>{w}.2f}" for k, w in (("tag_8_15_m", 12), ("light", 8), ("opening", 9),
                                          ("surface", 9), ("any", 7))), file=out)
    print(f"foreign objects in view per frame: mean {s['foreign_count_mean']:.2f}, histogram "
          f"(3 = 3 or more) {s['foreign_count_histogram']}", file=out)
    print(f"surfaces in view {s['surfaces_in_view']}: with a line in a tag channel's band "
          f"{s['surfaces_in_band']} ({s['share_frames_with_a_surface_in_band']:.3f} of frames), "
          f"that line level across the surface {s['surface_hazards_in_view']} "
          f"({s['share_frames_with_a_hazard']:.3f} of frames)", file=out)
    if args.json:
        print(json.dumps(s))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
