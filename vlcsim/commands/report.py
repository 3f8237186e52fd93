"""``vlcsim report [--tiny|--quick|--full] --out DIR [--only NAME,…] [--seed N] [--photos DIR] [--json]``.

Runs the thesis's chapter 3 and 4 items (:mod:`vlcsim.report`) and writes ``DIR/index.md``
(every figure, the table "quantity | thesis | vlcsim | difference", the command regenerating
each entry) and ``DIR/report.json`` (the rows). Progress goes to stderr; with ``--json`` stdout
is one JSON document: the summary (paths, entries, rows).
"""

from __future__ import annotations

from pathlib import Path

from vlcsim.commands import add_command
from vlcsim.errors import ParameterError


def register(sub) -> None:
    p = add_command(
        sub, "report", summary="reproduce the thesis's chapter 3–4 results as a report",
        description="Reproduce the figures and tables of the thesis's chapters 3 and 4 with the "
        "simulator and write a report: DIR/index.md (every figure, the table of thesis and "
        "simulated numbers, the command that regenerates each entry) and DIR/report.json. The "
        "'twin' entry compares against real Luxapose photos and is skipped, with a note, "
        "when none are found.",
        examples=["vlcsim report --quick --out report",
                  "vlcsim report --full --only twin --photos ~/luxapose --out report"])
    scale = p.add_mutually_exclusive_group()
    for name, text in (("tiny", "smallest, for tests"), ("quick", "minutes here (default)"),
                       ("full", "thesis-sized runs")):
        scale.add_argument(f"--{name}", dest="scale", action="store_const", const=name,
                           help=text)
    p.set_defaults(scale="quick", func=run)
    p.add_argument("--out", required=True, help="output folder (index.md, report.json, PNGs)")
    p.add_argument("--only", default=None, help="comma-separated entry names (default: all)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    p.add_argument("--photos", metavar="DIR", default=None,
                   help="folder of the real Luxapose photos for the twin entry (default: "
                        "$VLCSIM_REAL_PHOTOS, else the checkout's ../shared/real/luxapose where "
                        "it exists; without photos the entry is a note)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON document")


def run(args) -> int:
    import sys

    from vlcsim.io import print_json
    from vlcsim.report import run_report, select, write_report

    select(args.only)  # bad names fail before any work
    if args.photos is not None and not Path(args.photos).is_dir():
        raise ParameterError("--photos", args.photos, "an existing folder of the real photos")
    out = Path(args.out)
    existing = next((q for q in (out, *out.parents) if q.exists()), Path("."))
    if not existing.is_dir():
        raise ParameterError("out", args.out, f"a folder ({existing} is a file)")

    def say(text):
        print(f"vlcsim report: {text}", file=sys.stderr, flush=True)

    entries = run_report(out, scale=args.scale, only=args.only, seed=args.seed, progress=say,
                         photos=args.photos)
    index, data = write_report(entries, out, scale=args.scale, seed=args.seed)
    say(f"wrote {index} and {data} ({sum(e.seconds for e in entries):.1f} s)")
    if args.json:
        print_json({"index": str(index), "report_json": str(data), "scale": args.scale,
                    "seed": args.seed, "seconds": sum(e.seconds for e in entries),
                    "entries": [e.to_dict() for e in entries]})
    else:
        for e in entries:
            for r in e.rows:
                t, v = ("—" if r[k] is None else f"{r[k]:.4g}" for k in ("thesis", "vlcsim"))
                print(f"{e.name:16s} {r['quantity'][:44]:44s} {t:>10s} {v:>10s} {r['unit']}")
    return 0
