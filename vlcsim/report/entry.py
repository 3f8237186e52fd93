"""What one report entry returns, its table rows, figures and shared settings.

Every thesis item of chapters 3 and 4 is a module of :mod:`vlcsim.report` with a function
``run(scale, out_dir, seed) -> Entry``. A row puts a number the run computed (``vlcsim``) beside
the thesis's published number (``thesis``, ``None`` where the thesis gives only a figure or a
qualitative statement), with ``difference = vlcsim − thesis`` in the row's unit.
"""

from __future__ import annotations

import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from vlcsim.errors import check_choice

#: Report scales: ``tiny`` for the test, ``quick`` (default, minutes here), ``full``.
SCALES = ("tiny", "quick", "full")

#: Row fields, in order.
ROW_FIELDS = ("quantity", "thesis", "vlcsim", "unit", "difference", "note")


@dataclass
class Entry:
    """One thesis item: its figures (PNG paths), table rows and the command that regenerates it."""

    name: str
    title: str
    figures: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    command: str = ""
    seconds: float = 0.0
    summary: str = ""

    def to_dict(self) -> dict:
        """Plain-dict form (for report.json and ``--json``)."""
        return {"name": self.name, "title": self.title, "figures": [str(p) for p in self.figures],
                "rows": self.rows, "command": self.command, "seconds": self.seconds,
                "summary": self.summary}


def row(quantity: str, thesis, value, unit: str, note: str) -> dict:
    """A table row; ``difference`` is ``value − thesis`` when both are numbers.

    ``thesis`` is the thesis's published number (cite figure/table/page in ``note``) or ``None``;
    ``value`` is what the run computed (a finite float, or a bool for yes/no claims).
    """
    if isinstance(value, bool):
        diff = None if thesis is None else float(value) - float(thesis)
        value = float(value)
    else:
        value = float(value)
        diff = None if thesis is None else value - float(thesis)
    return {"quantity": quantity, "thesis": None if thesis is None else float(thesis),
            "vlcsim": value, "unit": unit, "difference": diff, "note": note}


def check_scale(scale: str) -> str:
    """``scale`` if it is one of :data:`SCALES` (one-line error otherwise)."""
    return check_choice("scale", scale, SCALES)


def pick(scale: str, tiny, quick, full):
    """The setting for ``scale``."""
    return {"tiny": tiny, "quick": quick, "full": full}[check_scale(scale)]


def command(name: str, scale: str, seed: int) -> str:
    """The command line that regenerates entry ``name`` into ``report/``."""
    return shlex.join(["vlcsim", "report", f"--{scale}", "--only", name, "--seed", str(seed),
                       "--out", "report"])


def pyplot():
    """matplotlib's pyplot on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path) -> Path:
    """Write a matplotlib figure as PNG atomically and close it."""
    from vlcsim.io import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    pyplot().close(fig)
    return path


def finite(x) -> bool:
    """Whether ``x`` is a finite number."""
    return isinstance(x, (int, float)) and math.isfinite(x)
