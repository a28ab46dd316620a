"""What a ``vpec`` subcommand implements, and the helpers they share."""

from __future__ import annotations

import abc
import argparse
import json
import sys
from typing import Any

import yaml

from vpec_skills.errors import InvalidInputError
from vpec_skills.utils import jsonable

__all__ = ["Command", "add_json_flag", "emit_json", "parse_options"]


class Command(abc.ABC):
    """A ``vpec`` subcommand, registered in the ``vpec_skills.commands`` entry-point namespace.

    The first line of the subclass's docstring is its one-line help.
    """

    @abc.abstractmethod
    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare this command's arguments (it may add its own subparsers)."""

    @abc.abstractmethod
    def run(self, args: argparse.Namespace) -> int:
        """Do the work; return the exit code. Raise VpecError for a clear, one-line failure."""


def parse_options(pairs: list[str] | None) -> dict[str, Any]:
    """``["key=value", ...]`` -> dict, values parsed as YAML scalars (numbers, true, lists...)."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise InvalidInputError(f"option {pair!r} must look like key=value")
        key, value = pair.split("=", 1)
        try:
            out[key.strip()] = yaml.safe_load(value) if value != "" else ""
        except yaml.YAMLError:
            out[key.strip()] = value
    return out


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """Add ``--json``: print one machine-readable JSON document on stdout."""
    parser.add_argument(
        "--json", action="store_true", help="print one machine-readable JSON document on stdout"
    )


def emit_json(doc: Any) -> None:
    """Print ``doc`` as the single JSON document on stdout."""
    json.dump(doc, sys.stdout, indent=2, default=jsonable)
    sys.stdout.write("\n")
