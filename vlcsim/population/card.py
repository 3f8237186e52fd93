"""The dataset card (``card.md`` with ``card.png``): what was drawn, as counts and histograms of
the strata, so a user sees the population before scoring on it."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

#: Strata plotted on the card (label key → axis title).
PLOTTED = {"distance_m": "distance (m)", "rows": "rows in blob", "periods": "band periods",
           "predicted_snr_db": "predicted SNR (dB)", "incidence_deg": "incidence (deg)"}


def card_summary(labels: list[dict], rooms: list[dict]) -> dict:
    """Counts and strata values of a dataset's labels and room records."""
    tags = [led for lab in labels for led in lab["leds"] if led["role"] == "tag" and led["visible"]]
    return {
        "images": len(labels), "rooms": len(rooms),
        "room_kinds": dict(Counter(r["room"]["kind"] for r in rooms)),
        "cameras": dict(Counter(lab["camera_name"] for lab in labels)),
        "jpeg_quality": dict(Counter("png" if lab["jpeg_quality"] is None else
                                     f"{10 * (lab['jpeg_quality'] // 10)}s" for lab in labels)),
        "portrait": sum(lab["portrait"] for lab in labels),
        "auto_exposure": sum(lab["auto_exposure"] for lab in labels),
        "unsafe_plans": sum(not r["room"]["plan_safe"] for r in rooms),
        "visible_tags": len(tags),
        "images_with_foreign_lights": sum(bool(lab["foreign_in_view"]) for lab in labels),
        "foreign_objects_in_view": dict(Counter(o["class"] for lab in labels
                                                for o in lab.get("foreign_objects", ()) if o["in_view"])),
        "images_by_foreign_count": dict(Counter(min(lab.get("foreign_count", 0), 3) for lab in labels)),
        "strata": {k: [t["strata"][k] for t in tags if t["strata"].get(k) is not None]
                   for k in PLOTTED},
        "exposure_s": [lab["exposure_s"] for lab in labels],
        "ceiling_m": [r["room"]["ceiling_m"] for r in rooms],
    }


def write_card(folder, manifest: dict, labels: list[dict]) -> Path:
    """Write ``card.md`` and ``card.png`` into the dataset folder."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vlcsim.io import atomic_path

    folder = Path(folder)
    rooms = [json.loads((folder / r["record"]).read_text()) for r in manifest["rooms"]]
    s = card_summary(labels, rooms)
    panels = {**{PLOTTED[k]: v for k, v in s["strata"].items()},
              "exposure (µs)": [1e6 * e for e in s["exposure_s"]], "ceiling (m)": s["ceiling_m"]}
    fig, axes = plt.subplots(2, 4, figsize=(14, 6))
    for ax, (title, values) in zip(axes.ravel(), panels.items(), strict=False):
        values = np.asarray(values, np.float64)
        ax.hist(values[np.isfinite(values)], bins=20, color="tab:blue")
        ax.set_title(f"{title} (n = {values.size})")
    axes.ravel()[-1].bar(list(s["cameras"]), list(s["cameras"].values()), color="tab:green")
    axes.ravel()[-1].set_title("images per camera")
    fig.tight_layout()
    with atomic_path(folder / "card.png") as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)

    def counts(d):
        return ", ".join(f"{k} {v}" for k, v in sorted(d.items()))

    cost = manifest.get("cost", {})
    lines = [f"# Dataset card: {manifest['name']}", "",
             f"vlcsim {manifest['provenance']['vlcsim_version']} population dataset "
             f"(`{manifest['format']}` v{manifest['version']}), seed {manifest['seed']}, variant "
             f"{manifest['provenance']['variant']}.", "",
             "| | |", "|---|---|",
             f"| images / rooms | {s['images']} / {s['rooms']} |",
             f"| room kinds | {counts(s['room_kinds'])} |",
             f"| cameras (images) | {counts(s['cameras'])} |",
             f"| JPEG quality (images) | {counts(s['jpeg_quality'])} |",
             f"| portrait / auto-exposed images | {s['portrait']} / {s['auto_exposure']} |",
             f"| rooms with an unsafe plan | {s['unsafe_plans']} |",
             f"| visible tags (all images) | {s['visible_tags']} |",
             f"| images with foreign lights in view | {s['images_with_foreign_lights']} |",
             f"| foreign objects in view (all images) | {counts(s['foreign_objects_in_view'])} |",
             f"| images by foreign objects in view (3: 3 or more) | "
             f"{counts(s['images_by_foreign_count'])} |",
             f"| splits (images) | {counts({k: len(v) for k, v in manifest['splits'].items()})} |",
             f"| cost | {cost.get('seconds', 0):.1f} s, {cost.get('images_per_s') or 0:.2f} images/s "
             f"({cost.get('executor', '')}) |", "",
             "Strata of the visible tags (median [p10, p90]):", ""]
    for k, title in PLOTTED.items():
        v = np.asarray(s["strata"][k], np.float64)
        if v.size:
            lines.append(f"- {title}: {np.median(v):.3g} [{np.percentile(v, 10):.3g}, "
                         f"{np.percentile(v, 90):.3g}] (n = {v.size})")
    lines += ["", "![drawn distributions](card.png)", "",
              "Labels, COCO export and scoring: docs/population.md, docs/score.md.", ""]
    with atomic_path(folder / "card.md") as tmp:
        tmp.write_text("\n".join(lines))
    return folder / "card.md"
