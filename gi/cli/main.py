"""`gi-bake`: the command line. Each subcommand is a thin call into the Python API; the
commands live by group in gi/cli/ (sh, scene, bake, folder), their flags in gi/cli/options.py.

Errors a user can cause are `GiError`s: printed as one line (in flags, not setting names),
exit status 1. Ctrl-C exits 130 and SIGTERM 143, with nothing half-written (every output is
renamed into place only when complete, a bake folder swapped in whole).
"""

from __future__ import annotations

import argparse
import difflib
import faulthandler
import os
import signal
import sys

from gi import __version__
from gi.cli import bake, folder, scene, sh
from gi.cli.options import in_flags
from gi.core.errors import GiError


class HelpFormatter(argparse.HelpFormatter):
    """Every option's default in its help, written one way: "(default: X)"."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("(default" in text or not action.option_strings or action.default in (
                None, False, argparse.SUPPRESS) or isinstance(action, argparse._VersionAction)):
            return text
        return f"{text} (default: %(default)s)"


class OneLineParser(argparse.ArgumentParser):
    """A wrong flag or value is one line, as every other error (--help shows the usage)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (--help lists the options)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="gi-bake", formatter_class=HelpFormatter,
        description="gi: precomputed diffuse global illumination on OpenCL — "
        "SH irradiance environment maps and lightmap bakes (docs/ in the repository)")
    parser.add_argument("--version", action="version", version=f"gi-bake {__version__}")
    parser.add_argument("--device", default=None,
                        help="OpenCL device: index or name substring (default: $GI_DEVICE, "
                             "else a GPU, else the CPU)")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in (sh, scene, bake, folder):
        group.add_commands(sub)
    for sub_parser in sub.choices.values():  # --device also after the subcommand
        sub_parser.add_argument("--device", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
        sub_parser.formatter_class = HelpFormatter
    return parser


def _did_you_mean(parser: argparse.ArgumentParser, argv: list[str]) -> None:
    """A mistyped command gets the nearest one named, as git does."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    word = next((a for a in argv if not a.startswith("-")), None)
    if word is None or word in sub.choices:
        return
    close = difflib.get_close_matches(word, list(sub.choices), n=1)
    if close:
        parser.error(f"no command {word!r}: did you mean {close[0]!r}?")


class Terminated(KeyboardInterrupt):
    """SIGTERM, unwinding as Ctrl-C does; the exit status says which (143, not 130)."""


def _terminate_like_interrupt() -> None:
    """SIGTERM unwinds like Ctrl-C, so temporary files are removed and finished outputs kept."""
    def handler(_signum, _frame):
        raise Terminated

    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (the API used from a worker): leave it be
        pass


def main(argv: list[str] | None = None) -> int:
    faulthandler.enable()  # a crash inside a driver (OpenCL, GL) still says where it was
    parser = build_parser()
    _did_you_mean(parser, sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    _terminate_like_interrupt()
    try:
        return args.func(args)
    except GiError as err:
        print(f"gi-bake: error: {in_flags(err)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as stop:
        print("gi-bake: interrupted; finished outputs are intact, none is half-written",
              file=sys.stderr)
        return 143 if isinstance(stop, Terminated) else 130  # 128 + SIGTERM or SIGINT
    except Exception as err:  # a bug in gi, not the user's input: one line unless debugging
        if os.environ.get("GI_DEBUG"):
            raise
        print(f"gi-bake: internal error: {type(err).__name__}: {err} "
              "(set GI_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return 70
