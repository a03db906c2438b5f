"""The ``pvp-workbench`` command line: one sub-command per module in this package.

Each sub-command module exposes ``register(subparsers)`` that adds its parser and sets
``func`` (taking the parsed args, returning an exit code). User errors derive from
:class:`pvp.errors.PvpError`; :func:`main` turns them into one line on stderr and exit code 2.
Without a sub-command, ``pvp-workbench`` opens the terminal app (:mod:`workbench.tui`) when
it runs in a terminal, and prints the help otherwise (a pipe, a CI job).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco


STARTING_INTERRUPTED = "pvp-workbench: interrupted while starting; nothing was written\n"


def _interrupted_while_starting(signum, frame) -> None:
    # The imports below take a second or two, and nothing has been written yet.
    sys.stderr.write(STARTING_INTERRUPTED)
    os._exit(130)


# Only where Ctrl-C would raise KeyboardInterrupt (not where the caller ignores it), and
# only from the main thread, the one Python lets set a handler.
_STARTING = (
    threading.current_thread() is threading.main_thread()
    and signal.getsignal(signal.SIGINT) is signal.default_int_handler
)
if _STARTING:
    signal.signal(signal.SIGINT, _interrupted_while_starting)

from pvp.errors import PvpError  # noqa: E402
from workbench.cli import ablate as ablate_cmd  # noqa: E402
from workbench.cli import collect as collect_cmd  # noqa: E402
from workbench.cli import compare as compare_cmd  # noqa: E402
from workbench.cli import correct as correct_cmd  # noqa: E402
from workbench.cli import evaluate as eval_cmd  # noqa: E402
from workbench.cli import export as export_cmd  # noqa: E402
from workbench.cli import info as info_cmd  # noqa: E402
from workbench.cli import scene as scene_cmd  # noqa: E402
from workbench.cli import teach as teach_cmd  # noqa: E402
from workbench.cli import train as train_cmd  # noqa: E402

if _STARTING:
    signal.signal(signal.SIGINT, signal.default_int_handler)

SUBCOMMANDS = (
    scene_cmd,
    collect_cmd,
    info_cmd,
    export_cmd,
    ablate_cmd,
    teach_cmd,
    train_cmd,
    eval_cmd,
    correct_cmd,
    compare_cmd,
)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line naming the fix, exit code 2.

    argparse prints the whole usage before the error; the usage is one ``--help`` away.
    Sub-command parsers are of the same class (``add_subparsers`` makes them so).
    """

    def error(self, message: str):  # noqa: D102 (argparse's hook)
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    parser = OneLineParser(
        prog="pvp-workbench",
        description=(
            "A MuJoCo workbench for 'Working Backwards: Learning to Place by Picking' (PvP): "
            "build the simulated world, collect placing demonstrations by reversing grasps, "
            "teach demonstrations by hand, and compare policies trained on both."
        ),
        epilog="Without a COMMAND, in a terminal, pvp-workbench opens its terminal app.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in SUBCOMMANDS:
        module.register(sub)
    return parser


def in_terminal() -> bool:
    """Whether both standard input and output are a terminal the app can draw on."""
    return sys.stdin.isatty() and sys.stdout.isatty()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    code = _run(argv)
    _forget_caught_interrupts()
    return code


def _run(argv: list[str] | None) -> int:
    try:  # the sub-commands' parsers import what their choices list: a second or so
        parser = build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:
        sys.stderr.write(STARTING_INTERRUPTED)
        return 130
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        if args.command is None and in_terminal():
            from workbench.tui import run as run_app

            return run_app()
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except PvpError as exc:
        print(f"pvp-workbench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _report_interrupt(args)
        return 130
    except BrokenPipeError:
        return _reader_went_away()


def _forget_caught_interrupts() -> None:
    """Let ``python -m`` exit with the code returned after a Ctrl-C the CLI caught.

    CPython 3.11 marks a KeyboardInterrupt that left a string ``eval`` (a namedtuple's
    constructor is made by one) as unhandled even when it was caught, and ``python -m`` then
    ends the process by SIGINT instead of with the code main returned (130). Every string
    ``eval`` clears that mark as it starts.
    """
    eval("None")


def _reader_went_away() -> int:
    """A reader that stopped early (``| head``): nothing more to say, and no traceback."""
    # Python flushes stdout again at exit, which would raise once more: point it at nothing.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return 128 + signal.SIGPIPE


def _report_interrupt(args: argparse.Namespace) -> None:
    """One line on stderr saying what the interrupted command kept."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C waits for it
    try:
        kept = getattr(args, "kept", None)
        try:
            what = kept(args) if kept is not None else "nothing was written"
        except Exception as exc:  # the report must not end in a traceback of its own
            what = f"what was kept could not be read back ({type(exc).__name__}: {exc})"
        print(f"pvp-workbench {args.command}: interrupted; {what}", file=sys.stderr)
    finally:
        signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":
    sys.exit(main())
