"""``vpec check-plugin NAMESPACE NAME``: run a registered plugin against its interface's contract.

One line per rule (PASS, FAIL or SKIP, then the rule; why under it), exit code 1 when any rule
fails. The rules are the checks of :mod:`vpec_skills.testing.contracts`, run by
:mod:`vpec_skills.testing.runner`. A camera, estimator, detector or sensor gets the companions its
constructor takes (``driver=``, ``camera=``): by default the driver and camera registered under
the plugin's own name, where there are such (``sim``, ``fake``), else the ``fake`` ones.
"""

from __future__ import annotations

import argparse
import importlib.util
from typing import Any

from vpec_skills.cli.base import Command, add_json_flag, emit_json, parse_options
from vpec_skills.errors import InvalidInputError
from vpec_skills.registry import available


def _companion_name(given: str | None, namespace: str, plugin: str) -> str:
    """The companion named on the command line, else the one of the plugin's own name, else
    ``fake``."""
    if given:
        return given
    return plugin if plugin in available(namespace) else "fake"


class CheckPluginCommand(Command):
    """Check a registered plugin against its interface's contract, one line per rule."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("namespace", help="drivers, cameras, estimators, detectors, sensors "
                            "or skills (or the full vpec_skills.NAMESPACE)")
        parser.add_argument("name", help="the plugin's registered name")
        parser.add_argument("--option", action="append", metavar="KEY=VALUE",
                            help="constructor option of the plugin (a skill's parameter)")
        parser.add_argument("--driver", help="companion driver (default: the plugin's own name "
                            "where a driver has it, else fake)")
        parser.add_argument("--driver-option", action="append", metavar="KEY=VALUE")
        parser.add_argument("--camera", help="companion camera, for frames (default: as the "
                            "driver)")
        parser.add_argument("--camera-option", action="append", metavar="KEY=VALUE")
        parser.add_argument("--estimator", help="skills: the rig's estimator (default fake)")
        parser.add_argument("--detector", help="skills: the rig's detector (default fake)")
        parser.add_argument("--allow-motion", action="store_true",
                            help="run the checks that move a real robot (clear its workspace)")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        if importlib.util.find_spec("pytest") is None:
            raise InvalidInputError("check-plugin runs the contracts under pytest: "
                                    "pip install 'vpec-skills[testing]'")
        from vpec_skills.testing.runner import (
            CONTRACTS,
            Companion,
            Rig,
            build_once,
            namespace_of,
            plugin_fixtures,
            run_contract,
        )

        ns = namespace_of(args.namespace)
        options = parse_options(args.option)
        driver = Companion(_companion_name(args.driver, "vpec_skills.drivers", args.name),
                           parse_options(args.driver_option))
        camera = Companion(_companion_name(args.camera or args.driver, "vpec_skills.cameras",
                                           args.name), parse_options(args.camera_option))
        skill_rig = {"driver": driver, "camera": camera,
                     "estimator": Companion(args.estimator or "fake"),
                     "detector": Companion(args.detector or "fake")}
        rig = Rig(driver, camera)
        try:
            fixtures = plugin_fixtures(ns, args.name, options, rig, skill_rig)
            build_once(ns, fixtures)
            results = run_contract(CONTRACTS[ns], fixtures, allow_motion=args.allow_motion)
        finally:
            rig.close()
        failed = sum(r.outcome == "FAIL" for r in results)
        if args.json:
            doc: dict[str, Any] = {
                "namespace": ns, "name": args.name, "contract": CONTRACTS[ns].__name__,
                "passed": failed == 0,
                "rules": [{"check": r.check, "rule": r.rule, "outcome": r.outcome,
                           "detail": r.detail} for r in results],
            }
            emit_json(doc)
        else:
            print(f"{ns} {args.name}: {CONTRACTS[ns].__name__}")
            for r in results:
                print(f"{r.outcome}  {r.rule}")
                if r.detail:
                    print(f"      {r.detail}")
            counts = {o: sum(r.outcome == o for r in results) for o in ("PASS", "FAIL", "SKIP")}
            print(f"{counts['PASS']} passed, {counts['FAIL']} failed, {counts['SKIP']} skipped")
        return 1 if failed else 0
