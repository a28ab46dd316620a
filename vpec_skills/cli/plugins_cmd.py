"""``vpec plugins``: list every registered plugin per namespace."""

from __future__ import annotations

import argparse

from vpec_skills.cli.base import Command, add_json_flag, emit_json
from vpec_skills.registry import COMMANDS_NAMESPACE, NAMESPACES, SKILLS_NAMESPACE, list_plugins


class PluginsCommand(Command):
    """List registered plugins per namespace, with distribution and description."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--namespace", action="append",
            choices=[*NAMESPACES, SKILLS_NAMESPACE, COMMANDS_NAMESPACE],
            help="only this namespace (repeatable)",
        )
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        namespaces = args.namespace or [*NAMESPACES, SKILLS_NAMESPACE, COMMANDS_NAMESPACE]
        infos = list_plugins(namespaces)
        if args.json:
            doc: dict[str, list[dict[str, object]]] = {ns: [] for ns in namespaces}
            for i in infos:
                doc[i.namespace].append(
                    {"name": i.name, "target": i.target, "distribution": i.distribution,
                     "description": i.description, "error": i.error}
                )
            emit_json(doc)
            return 0
        for ns in namespaces:
            print(ns)
            rows = [i for i in infos if i.namespace == ns]
            if not rows:
                print("  (none)")
            for i in rows:
                text = f"error: {i.error}" if i.error else i.description
                print(f"  {i.name:<12} {i.distribution:<14} {text}")
        return 0
