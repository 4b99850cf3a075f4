"""The ``primitives`` command: sub-commands discovered from the ``primitives.commands`` group.

Every package of the project registers its sub-commands as entry points, so this module never
imports the service, the robot or the clients: a sub-command is loaded only when it runs.
A command is a callable ``(argparse.ArgumentParser) -> handler`` that adds its arguments and
returns ``handler(args) -> int``.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from importlib.metadata import entry_points

from primitives.errors import PrimitivesError

__all__ = ["main"]

Handler = Callable[[argparse.Namespace], int]

# Order of the sub-commands in --help; others follow alphabetically.
_ORDER = (
    "demo", "train", "inspect", "plot", "convert", "evaluate", "serve", "router", "robot", "stream", "watch",
    "dashboard",
)  # fmt: skip


def _commands() -> dict[str, object]:
    found = {ep.name: ep for ep in entry_points(group="primitives.commands")}
    if not found:
        # Running from a source tree that was not installed: the offline commands still work.
        from primitives.cli import commands

        return {
            "train": commands.train_command,
            "inspect": commands.inspect_command,
            "plot": commands.plot_command,
            "convert": commands.convert_command,
            "evaluate": commands.evaluate_command,
        }
    return dict(sorted(found.items(), key=lambda kv: (_ORDER.index(kv[0]) if kv[0] in _ORDER else 99, kv[0])))


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    """The top-level parser and the (not yet loaded) commands."""
    parser = argparse.ArgumentParser(
        prog="primitives",
        description="Action and behavior primitives from human motion capture "
        "(spatio-temporal Isomap), recognized live over Zenoh and imitated by a simulated humanoid.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser, {"sub": sub, **_commands()}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``primitives`` command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser, found = build_parser()
    sub = found.pop("sub")
    # Load only the command that runs (and all of them for --help).
    wanted = next((a for a in argv if not a.startswith("-")), None)
    handlers: dict[str, Handler] = {}
    for name, ep in found.items():
        if wanted is not None and wanted in found and name != wanted:
            sub.add_parser(name, help=f"(see 'primitives {name} --help')")  # type: ignore[attr-defined]
            continue
        factory: Callable[[argparse.ArgumentParser], Handler] = ep.load() if hasattr(ep, "load") else ep  # type: ignore[assignment]
        doc = (factory.__doc__ or "").strip().splitlines()
        p = sub.add_parser(name, help=doc[0] if doc else None, description=" ".join(doc) or None)  # type: ignore[attr-defined]
        handlers[name] = factory(p)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return handlers[args.command](args)
    except PrimitivesError as error:
        # The project's own errors are the input's (a file, a setting, the data): one clear
        # line, no traceback. Anything else is a bug and says so, with its traceback.
        print(f"primitives {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Whoever read the output stopped (`primitives inspect x | head`): stop quietly, as
        # other command-line tools do, with the status of a pipe closed under them (128 + 13).
        # Later writes, the interpreter's last flush included, go nowhere.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception:
        traceback.print_exc()
        print(
            f"primitives {args.command}: internal error (a bug, not your input): the traceback above says where",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
