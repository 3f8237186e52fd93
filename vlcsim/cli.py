"""``vlcsim`` command line. Subcommands live in :mod:`vlcsim.commands`, one module each.

Every module there defines ``register(subparsers)``, which adds a parser whose ``func(args)``
returns an exit status; its ``description`` and ``epilog`` (one example) are plain text for users
(:data:`DESCRIPTION` is the top level's; ``tests/test_packaging.py`` checks them). Bad input
(:class:`vlcsim.errors.ParameterError`) and file-system errors (a missing file, a folder that is a
file, a read-only folder) print one line to stderr and exit with status 2. Ctrl-C at any moment
after :func:`main` starts prints one line (``vlcsim COMMAND: interrupted``, or ``vlcsim:
interrupted`` before the command is known) and exits with 130; a second Ctrl-C during the
clean-up ends the process at once, silently. A closed stdout (``| head``, also under ``--help``)
exits quietly with status 1, as Python's documentation of SIGPIPE recommends (stdout is pointed
at ``/dev/null`` so that the interpreter's last flush does not complain). With ``--json`` a
command's stdout is exactly one JSON document.

Only the standard library is imported at module level (the package's ``__init__`` holds only
its version), so the interrupt handling covers the imports of vlcsim and of every subcommand.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import pkgutil
import re
import signal
import sys
import textwrap

#: Option values that are numbers, so that ``--exposure-s -1e-3`` is a value, not an option.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

#: OSErrors about the user's paths, not bugs: one line, exit 2.
PATH_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, FileExistsError,
               PermissionError)
PATH_ERRNOS = {errno.EROFS, errno.ENOSPC, errno.ENAMETOOLONG, errno.EDQUOT}


#: ``vlcsim --help``'s text above the list of commands (plain text: users read it).
DESCRIPTION = """\
vlcsim simulates rolling-shutter phone cameras looking at LEDs that flicker at their own
frequencies, for visible light positioning: it renders scenes, runs the camera's sensor and image
pipeline, detects the LEDs by frequency and positions the camera from them.

Run 'vlcsim COMMAND --help' for a command's options and an example."""

EPILOG = """\
examples:
  vlcsim demo --out-dir demo     # the whole chain on the default scene
  vlcsim scenes                  # the bundled scenes and their LEDs"""


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, except that a description's or epilog's paragraphs (separated by a
    blank line) that hold indented lines, e.g. ``examples:`` and the commands under it, are
    printed as written; the other paragraphs are filled to the terminal's width."""

    def _fill_text(self, text, width, indent):
        paragraphs = []
        for para in text.strip("\n").split("\n\n"):
            if any(line.startswith("  ") for line in para.splitlines()):
                paragraphs.append(textwrap.indent(para, indent))
            else:
                paragraphs.append(textwrap.fill(" ".join(para.split()), width,
                                                initial_indent=indent, subsequent_indent=indent))
        return "\n\n".join(paragraphs)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit status 2, and which
    reads negative numbers (``-5``, ``-1e-3``) as option values; its help is
    :class:`HelpFormatter`'s."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def version() -> str:
    """The installed distribution's version, else the package's ``__version__``."""
    import importlib.metadata

    from vlcsim import __version__

    try:
        return importlib.metadata.version("vlcsim")
    except importlib.metadata.PackageNotFoundError:
        return __version__


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand found in :mod:`vlcsim.commands`."""
    from vlcsim import commands

    parser = OneLineParser(prog="vlcsim", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"vlcsim {version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser,
                                title="commands", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"vlcsim.commands.{info.name}").register(sub)
    return parser


def _os_message(err: OSError) -> str:
    if err.strerror and err.filename is not None:
        return f"{err.filename}: {err.strerror}"
    return str(err)


def main(argv=None) -> int:
    """Entry point of the ``vlcsim`` script."""
    where = ["vlcsim"]  # the command, once parsed: the interrupt line names it
    try:
        return _main(argv, where)
    except KeyboardInterrupt:
        return _interrupted(where[0])


def _main(argv, where: list) -> int:
    from vlcsim.errors import ParameterError
    from vlcsim.variant import VariantError

    command = where[0]
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit:  # --help, --version or a usage error: argparse exits
            sys.stdout.flush()  # `vlcsim --help | head -1`: a closed pipe shows here
            raise
        command = where[0] = f"vlcsim {args.command}"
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


def _interrupted(command: str) -> int:
    """Ctrl-C: one line, status 130; a second Ctrl-C from here on ends the process at once
    (the default action: no traceback, the shell sees 130 too)."""
    with contextlib.suppress(ValueError):  # not the main thread: keep Python's handler
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    with contextlib.suppress(OSError, ValueError):  # stderr closed
        print(f"{command}: interrupted", file=sys.stderr, flush=True)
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
