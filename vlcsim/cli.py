"""``vlcsim`` command line. Subcommands live in :mod:`vlcsim.commands`, one module each.

Every module there defines ``register(subparsers)``, which adds a parser whose ``func(args)``
returns an exit status. Bad input (:class:`vlcsim.errors.ParameterError`) and file-system errors
(a missing file, a folder that is a file, a read-only folder) print one line to stderr and exit
with status 2; Ctrl-C prints one line and exits with 130; a closed stdout (``| head``) exits
quietly with status 1. With ``--json`` a command's stdout is exactly one JSON document.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import pkgutil
import re
import sys

from vlcsim import __version__, commands
from vlcsim.errors import ParameterError
from vlcsim.variant import VariantError

#: Option values that are numbers, so that ``--exposure-s -1e-3`` is a value, not an option.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

#: OSErrors about the user's paths, not bugs: one line, exit 2.
PATH_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, FileExistsError,
               PermissionError)
PATH_ERRNOS = {errno.EROFS, errno.ENOSPC, errno.ENAMETOOLONG, errno.EDQUOT}


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit status 2, and which
    reads negative numbers (``-5``, ``-1e-3``) as option values."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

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


def _os_message(err: OSError) -> str:
    if err.strerror and err.filename is not None:
        return f"{err.filename}: {err.strerror}"
    return str(err)


def main(argv=None) -> int:
    """Entry point of the ``vlcsim`` script."""
    command = "vlcsim"
    try:
        args = build_parser().parse_args(argv)
        command = f"vlcsim {args.command}"
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except (ParameterError, VariantError) as err:
        print(f"{command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (`vlcsim … | head -1`): Python's documented recipe, so that the
        # interpreter's final flush of stdout does not complain either.
        with contextlib.suppress(OSError, ValueError):  # no file descriptor when captured
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as err:
        if not isinstance(err, PATH_ERRORS) and err.errno not in PATH_ERRNOS:
            raise
        print(f"{command}: error: {_os_message(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        _quiet_shutdown()
        return 130


def _quiet_shutdown() -> None:
    """After an interrupt has been reported in one line, keep libraries' exit-time cleanup (zarr's
    event-loop thread, interrupted mid-write) from printing tracebacks or warnings after it."""
    import logging

    sys.unraisablehook = lambda unraisable: None
    logging.disable(logging.CRITICAL)


if __name__ == "__main__":
    sys.exit(main())
