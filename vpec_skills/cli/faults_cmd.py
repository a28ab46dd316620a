"""``vpec faults``: the fault-injection campaign, a table or JSON; exit 1 if an invariant fails."""

from __future__ import annotations

import argparse
import platform
import sys
import time
from datetime import UTC, datetime
from typing import Any

from vpec_skills.cli.base import Command, add_json_flag, emit_json
from vpec_skills.errors import InvalidInputError
from vpec_skills.utils import progress


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def _names(text: str) -> list[str]:
    return [t for t in (s.strip() for s in text.split(",")) if t]


def machine() -> str:
    """CPU model and core count, for the record."""
    from vpec_skills.bench import machine as bench_machine

    m = bench_machine()
    return f"{m['cpu']}, {m['cores']} cores"


def format_table(rows: list[dict[str, Any]]) -> str:
    """The campaign table: one line per run."""
    head = ("fault", "skill", "seed", "outcome", "reason", "peak GT N", "stop ms", "invariants")
    lines = [head]
    for r in rows:
        tts = r["time_to_stop"]
        peak = r["peak_gt_force"]
        bad = [k for k, v in r["checks"].items() if not v]
        lines.append((
            r["fault"],
            r["skill"],
            str(r["seed"]),
            r["status"] or "-",
            r["reason"] or "-",
            "-" if peak is None else f"{peak:.2f}",
            "-" if tts is None else f"{1000 * tts:.0f}",
            "OK" if not bad else "FAIL " + ",".join(bad),
        ))
    widths = [max(len(x[i]) for x in lines) for i in range(len(head))]
    out = ["  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)) for line in lines]
    out.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(out)


class FaultsCommand(Command):
    """Run the fault-injection campaign (every fault against each skill) and check invariants.

    Prints fault, skill, outcome, reason, peak ground-truth force, time from the fault being
    detectable to the stop command, and whether the invariants held; exits 1 if one failed.
    """

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        from vpec_skills.experiments.faults import FAULTS, SKILLS

        add_json_flag(parser)
        parser.add_argument(
            "--seeds", type=_positive_int, default=3, help="seeds per (fault, skill) (default 3)"
        )
        parser.add_argument(
            "--quick", action="store_true", help="shorter skills (path, hold time): for CI"
        )
        parser.add_argument(
            "--skills",
            type=_names,
            default=list(SKILLS),
            help=f"comma-separated skills (default all: {','.join(SKILLS)})",
        )
        parser.add_argument(
            "--faults",
            type=_names,
            default=list(FAULTS),
            help=f"comma-separated faults (default all: {','.join(FAULTS)})",
        )
        parser.add_argument("--driver", default="sim", help="driver plugin (default sim)")
        parser.add_argument("--camera", default="sim", help="camera plugin (default sim)")
        parser.add_argument(
            "--estimator", default="oracle", help="estimator plugin (default oracle)"
        )
        parser.add_argument(
            "--detector", default="color",
            help="detector plugin for grasp (default color, preset penny; 'truth' = the sim's "
                 "ground-truth poses, said so in the summary)",
        )

    def run(self, args: argparse.Namespace) -> int:
        from vpec_skills.experiments.faults import (
            FAULTS,
            SKILLS,
            CampaignConfig,
            RunRecord,
            campaign_runs,
            format_summary,
            run_campaign,
            sim_rig,
            summary,
        )

        for name in args.faults:
            if name not in FAULTS:
                raise InvalidInputError(f"unknown fault {name!r}; faults: {', '.join(FAULTS)}")
        for name in args.skills:
            if name not in SKILLS:
                raise InvalidInputError(f"unknown skill {name!r}; skills: {', '.join(SKILLS)}")
        cfg = CampaignConfig(
            skills=tuple(args.skills),
            faults=tuple(args.faults),
            seeds=tuple(range(args.seeds)),
            quick=args.quick,
        )
        rig = sim_rig()
        rig = type(rig)(**{
            **rig.__dict__,
            "driver": args.driver,
            "camera": args.camera,
            "estimator": args.estimator,
            "detector": args.detector,
            "detector_options": rig.detector_options if args.detector == "color" else {},
        })
        runs = campaign_runs(cfg)
        t0 = time.monotonic()
        bar = progress(
            total=len(runs), desc="faults", unit="run", disable=True if args.json else None
        )

        def on_run(rec: RunRecord) -> None:
            bar.set_postfix_str(f"{rec.fault}/{rec.skill}: {'ok' if rec.ok else 'FAIL'}")
            bar.update(1)

        try:
            records = run_campaign(cfg, rig, on_run=on_run)
        finally:
            bar.close()
        rows = [r.to_dict() for r in records]
        summ = summary(records, detector=rig.detector)
        summ["wall_s"] = round(time.monotonic() - t0, 1)
        summ["machine"] = machine()
        summ["python"] = platform.python_version()
        summ["date"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
        if args.json:
            emit_json({"summary": summ, "runs": rows})
        else:
            print(format_table(rows))
            print()
            print(f"{format_summary(summ)}; {summ['wall_s']} s on {summ['machine']}")
        if summ["invariant_failures"]:
            print(
                f"vpec faults: invariants failed in {', '.join(summ['failed_runs'])}",
                file=sys.stderr,
            )
            return 1
        return 0
