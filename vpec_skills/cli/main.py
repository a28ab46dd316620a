"""Entry point of the ``vpec`` command: builds the parser from the commands namespace."""

from __future__ import annotations

import argparse
import inspect
import os
import sys
from collections.abc import Sequence

from vpec_skills.errors import VpecError


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and one clear line naming the command."""


def one_line(exc: BaseException, limit: int = 400) -> str:
    """An error as one line for people: its text with newlines folded, cut at ``limit``."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    """The top-level parser and the command objects by name."""
    from importlib.metadata import entry_points

    from vpec_skills import __version__
    from vpec_skills.registry import COMMANDS_NAMESPACE

    parser = _Parser(
        prog="vpec",
        description="Visual pressure estimation and control for soft robotic grippers.",
    )
    parser.add_argument("--version", action="version", version=f"vpec-skills {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands: dict[str, object] = {}
    for ep in sorted(entry_points(group=COMMANDS_NAMESPACE), key=lambda e: e.name):
        if ep.name in commands:
            continue
        try:
            cls = ep.load()
        except Exception as exc:
            p = sub.add_parser(ep.name, help=f"(broken: {type(exc).__name__}: {exc})")
            commands[ep.name] = exc
            continue
        doc = (inspect.getdoc(cls) or "").strip().splitlines()
        first = doc[0] if doc else ""
        p = sub.add_parser(ep.name, help=first, description=" ".join(doc) or None)
        cmd = cls()
        cmd.add_arguments(p)
        commands[ep.name] = cmd
    return parser, commands


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``vpec``; errors print one line on stderr and give a non-zero exit code.

    Ctrl-C or SIGTERM exits 130 or 143 once the command has stopped the robot and kept what it
    had (:mod:`vpec_skills.cli.signals`); a second one exits at once.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser, commands = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help(sys.stderr)
        return 2
    cmd = commands[args.command]
    if isinstance(cmd, Exception):
        print(f"vpec {args.command}: this command failed to load: {cmd}", file=sys.stderr)
        return 1
    from vpec_skills.cli.signals import Interrupts

    interrupts = Interrupts().install()
    try:
        return int(cmd.run(args) or 0)  # type: ignore[attr-defined]
    except VpecError as exc:
        print(f"vpec {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"vpec {args.command}: interrupted ({interrupts.name})", file=sys.stderr)
        return interrupts.exit_code
    except (OSError, ValueError) as exc:
        print(f"vpec {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except Exception as exc:
        if os.environ.get("VPEC_DEBUG"):
            raise
        print(
            f"vpec {args.command}: internal error: {type(exc).__name__}: {one_line(exc)} "
            "(set VPEC_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 1
    finally:
        interrupts.restore()


if __name__ == "__main__":
    sys.exit(main())
