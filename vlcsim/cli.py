"""``vlcsim`` command line. Subcommands live in :mod:`vlcsim.commands`, one module each.

Every module there defines ``register(subparsers)``, which adds a parser whose ``func(args)``
returns an exit status. Bad input (:class:`vlcsim.errors.ParameterError`) prints one line to stderr
and exits with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from vlcsim import __version__, commands
from vlcsim.errors import ParameterError
from vlcsim.variant import VariantError


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand found in :mod:`vlcsim.commands`."""
    parser = OneLineParser(prog="vlcsim", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"vlcsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"vlcsim.commands.{info.name}").register(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``vlcsim`` script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ParameterError as err:
        print(f"vlcsim {args.command}: error: {err}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError) as err:
        print(f"vlcsim {args.command}: error: {err}", file=sys.stderr)
        return 2
    except VariantError as err:
        print(f"vlcsim {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
