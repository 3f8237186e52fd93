"""CLI subcommands: every module here defines ``register(subparsers)``; ``vlcsim.cli`` finds them."""

from __future__ import annotations


def add_command(sub, name: str, *, summary: str, description: str, examples: list[str]):
    """The parser of subcommand ``name``: its one line in ``vlcsim --help``, its description,
    and its example command lines as the epilog (``tests/test_cli.py`` runs their parsing)."""
    label = "example:" if len(examples) == 1 else "examples:"
    return sub.add_parser(name, help=summary, description=description,
                          epilog="\n".join([label, *("  " + e for e in examples)]))
