"""``hover-gs``: the ground-station command line.

Each subcommand lives in its own module under ``groundstation.commands`` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable ``(args) -> int``.
User mistakes raise :class:`groundstation.errors.UserError` (or ``links.transport.LinkError``) and end
here as one line on stderr with a non-zero exit code, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from links.transport import LinkError
from links.urls import LinkUrlError

from .errors import UserError

# Order is the order of `hover-gs --help`.
COMMAND_MODULES = [
    "sim",
    "sweep",
    "run",
    "vehicles",
    "replay",
    "latency",
    "link_profiles",
    "bench",
    "calibrate",
    "reproduce",
    "bt",
    "keygen",
    "dialect",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hover-gs",
        description="Ground-station autopilot for an R/C hovercraft over MAVLink 2 (after Kulis, 2006).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"groundstation.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"hover-gs: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except LinkError as exc:    # a malformed URL is the user's mistake (2); a link that will not open, 1
        print(f"hover-gs: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, LinkUrlError) else 1
    except KeyboardInterrupt:
        print("hover-gs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `hover-gs ... | head`: the reader left; say nothing more (stdout is gone) and exit as a shell would
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
