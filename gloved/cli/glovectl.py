"""``glovectl``: the command-line client, one entry point over all of gloved.

Each group of subcommands lives in its own module with a ``register(subparsers)`` function that
adds its parsers and sets ``func`` (``args -> int`` exit code) on each; a new group is one more
name in :data:`COMMAND_MODULES`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

#: modules providing subcommands (each has ``register(subparsers)``)
COMMAND_MODULES = (
    "gloved.cli.daemon",  # status, watch, calibrate
    "gloved.cli.recording",  # record, replay
    "gloved.cli.fake",  # fake
    "gloved.cli.model",  # fit, evaluate
    "gloved.cli.soak",  # soak
    "gloved.cli.view",  # view
)


class OneLineParser(argparse.ArgumentParser):
    """A parser whose usage errors are one line naming the problem and where to look (exit 2);
    every subcommand's parser is one too (argparse makes them of the parent's class)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message}; see `{self.prog} --help`\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="glovectl", description="Talk to the gloved service, fake gloves and glove models."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        print("glovectl: name a command (see the list above)", file=sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    except Exception as err:  # the last line of defence: one line, no traceback
        print(
            f"glovectl {args.command}: {_describe(err)}; fix: see `glovectl {args.command} "
            "--help`, or report this with the command you ran",
            file=sys.stderr,
        )
        return 1


def _describe(err: BaseException) -> str:
    """One line for an error nobody translated: its type and the first line of its message
    (Zenoh's errors append source paths after two spaces and "at")."""
    text = str(err).split("  at ", 1)[0].strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


if __name__ == "__main__":
    sys.exit(main())
