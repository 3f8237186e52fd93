"""The thesis's chapter 3 and 4 results, reproduced by the simulator, in one generated report.

:data:`ENTRIES` maps each thesis item to its module, whose ``run(scale, out_dir, seed)`` returns
an :class:`~vlcsim.report.entry.Entry` (figures, rows, the command that regenerates it).
:func:`run_report` runs a selection; :func:`write_report` writes ``index.md`` (every figure, the
table "quantity | thesis | vlcsim | difference", the commands) and ``report.json`` (the list of
rows), each atomically.
"""

from __future__ import annotations

import inspect
import json
import time
from pathlib import Path

from vlcsim.errors import ParameterError, check_int
from vlcsim.report import (
    detector_limits,
    ekf,
    ekf_improved,
    false_ids,
    fig3_2,
    fig3_3,
    fig3_4,
    fig3_5,
    imu_propagation,
    snr_detection,
    table3_1,
    twin,
)
from vlcsim.report.entry import ROW_FIELDS, SCALES, Entry, check_scale, finite

__all__ = ["ENTRIES", "SCALES", "Entry", "run_report", "select", "write_report"]

#: Entry name → module (thesis order).
ENTRIES = {m.NAME: m for m in (fig3_2, fig3_3, fig3_4, fig3_5, table3_1, snr_detection,
                               imu_propagation, ekf, ekf_improved, false_ids, twin,
                               detector_limits)}


def select(only=None) -> list[str]:
    """Entry names from a comma-separated string or a list (``None``: all), in thesis order."""
    if only is None:
        return list(ENTRIES)
    names = [n.strip() for n in (only.split(",") if isinstance(only, str) else only)]
    names = [n for n in names if n]
    unknown = [n for n in names if n not in ENTRIES]
    if unknown or not names:
        raise ParameterError("only", ",".join(unknown) or only,
                             "comma-separated entry names from: " + ", ".join(ENTRIES))
    return [n for n in ENTRIES if n in names]


def run_report(out_dir, *, scale: str = "quick", only=None, seed: int = 0,
               progress=None, photos=None) -> list[Entry]:
    """Run the selected entries into ``out_dir``; ``progress(text)`` is told of each (and of an
    entry that did not run, in one line: why). ``photos``: the folder of the real Luxapose photos
    for the entries that compare against them (``twin``; default
    :func:`vlcsim.report.twin.photos_folder`'s)."""
    check_scale(scale)
    seed = check_int("seed", seed, 0, 2**31 - 1)
    names = select(only)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for i, name in enumerate(names, 1):
        if progress:
            progress(f"[{i}/{len(names)}] {name}: {ENTRIES[name].TITLE} …")
        t0 = time.perf_counter()
        module = ENTRIES[name]
        extra = {"photos": photos} if "photos" in inspect.signature(module.run).parameters else {}
        entry = module.run(scale, out_dir, seed, **extra)
        entry.seconds = time.perf_counter() - t0
        _check_rows(entry)
        entries.append(entry)
        if progress and is_note(entry):
            progress(f"[{i}/{len(names)}] {name}: {entry.rows[0]['note']}")
        elif progress:
            progress(f"[{i}/{len(names)}] {name}: {len(entry.rows)} rows, "
                     f"{len(entry.figures)} figures, {entry.seconds:.1f} s")
    return entries


def is_note(entry: Entry) -> bool:
    """Whether ``entry`` is a "not run" note: one row, no number at all, no figure (an entry whose
    inputs, e.g. the real photos, are absent)."""
    return (len(entry.rows) == 1 and not entry.figures
            and all(entry.rows[0][k] is None for k in ("thesis", "vlcsim", "difference")))


def _check_rows(entry: Entry) -> None:
    for r in entry.rows:
        if tuple(r) != ROW_FIELDS or not (finite(r["vlcsim"]) or is_note(entry)):
            raise ValueError(f"{entry.name}: row {r!r} is not a computed, finite row")


def _fmt(x) -> str:
    if x is None:
        return "—"
    if x == 0:
        return "0"
    return f"{x:.4g}"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def report_rows(entries) -> list[dict]:
    """The rows of every entry, each with its entry's name (report.json)."""
    return [{"entry": e.name, **r} for e in entries for r in e.rows]


def write_report(entries, out_dir, *, scale: str, seed: int) -> tuple[Path, Path]:
    """Write ``out_dir/index.md`` and ``out_dir/report.json``; returns their paths."""
    from vlcsim.io import atomic_path

    out_dir = Path(out_dir)
    total = sum(e.seconds for e in entries)
    lines = ["# vlcsim against the thesis (chapters 3 and 4)", "",
             f"Scale `{scale}`, seed {seed}, {len(entries)} entries, {total:.1f} s. Every "
             "`vlcsim` number is computed by this run; `thesis` is the published number (— where "
             "the thesis gives only a figure or a statement); difference = vlcsim − thesis. The "
             "thesis measured a real iPhone 6 and a real IMU recording; vlcsim simulates them, "
             "so the notes say where and why they differ.", "",
             "| entry | quantity | thesis | vlcsim | unit | difference | note |",
             "|---|---|---|---|---|---|---|"]
    for e in entries:
        for r in e.rows:
            lines.append(f"| {e.name} | {_cell(r['quantity'])} | {_fmt(r['thesis'])} | "
                         f"{_fmt(r['vlcsim'])} | {r['unit']} | {_fmt(r['difference'])} | "
                         f"{_cell(r['note'])} |")
    for e in entries:
        lines += ["", f"## {e.title}", "", f"{e.summary} ({e.seconds:.1f} s)", ""]
        for fig in e.figures:
            rel = Path(fig).resolve().relative_to(out_dir.resolve())
            lines.append(f"![{rel.stem}]({rel.as_posix()})")
        lines += ["", "| quantity | thesis | vlcsim | difference |", "|---|---|---|---|"]
        lines += [f"| {_cell(r['quantity'])} | {_fmt(r['thesis'])} | {_fmt(r['vlcsim'])} {r['unit']} | "
                  f"{_fmt(r['difference'])} |" for r in e.rows]
        lines += ["", "Regenerate:", "", "```", e.command, "```"]
    index, data = out_dir / "index.md", out_dir / "report.json"
    with atomic_path(index) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with atomic_path(data) as tmp:
        tmp.write_text(json.dumps(report_rows(entries), indent=1, ensure_ascii=False) + "\n",
                       encoding="utf-8")
    return index, data
