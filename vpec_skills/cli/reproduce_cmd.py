"""``vpec reproduce``: re-run the paper's four experiments in the simulated world.

Ctrl-C or SIGTERM stops the trial running (and the worker processes), writes the report of
what finished and the trials logged so far, ``CANCELLED`` (``INTERRUPTED``), and exits 130 or
143.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vpec_skills.cli.base import Command, add_json_flag, emit_json
from vpec_skills.errors import InvalidInputError
from vpec_skills.fusion import SENSES


class ReproduceCommand(Command):
    """Reproduce the paper's experiments (Table I, Fig. 5, Fig. 6, Table II) in simulation."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        from vpec_skills.experiments.common import BEYOND, ESTIMATORS, EXPERIMENTS

        parser.add_argument("--quick", action="store_true",
                            help="the reduced version (CI, under 5 minutes on 2 cores)")
        parser.add_argument("--out", default="reproduce_report",
                            help="report folder (report.md, report.json, plots)")
        parser.add_argument("--seed", type=int, default=0, help="seeds every trial")
        parser.add_argument("--scene", default=None,
                            help="scene preset or YAML file replacing the experiments' worlds")
        parser.add_argument("--estimator", default="vpecnet", choices=ESTIMATORS,
                            help="the estimator evaluated (the oracle runs beside vpecnet)")
        parser.add_argument("--variant", default="light", choices=("light", "full"),
                            help="vpecnet model variant")
        parser.add_argument("--model", action="append", default=None, metavar="GRIPPER=PATH",
                            help="use this checkpoint instead of the bundled model for GRIPPER")
        parser.add_argument("--oracle", dest="oracle", action="store_true", default=None,
                            help="run the oracle upper bound beside the learned model "
                            "(default in the full run)")
        parser.add_argument("--no-oracle", dest="oracle", action="store_false",
                            help="skip the oracle upper bound (default with --quick)")
        parser.add_argument("--only", default=None,
                            help=f"comma-separated subset of {','.join(EXPERIMENTS)} (default all "
                            f"of them), or past the paper: {','.join(BEYOND)}")
        parser.add_argument("--rate", type=float, default=None,
                            help="camera/control rate in Hz for all experiments (default: 12 Hz, "
                            "the paper's)")
        parser.add_argument("--latency", type=float, default=None, metavar="S",
                            help="the sim's frame-to-command latency in s (default: the bundled "
                            "estimator's measured one; 0 = lock-step)")
        parser.add_argument("--sense", choices=SENSES, default="fused",
                            help="the skills' force sense: fused (default), mechanics or vision")
        parser.add_argument("--workers", type=int, default=1,
                            help="parallel worker processes for the trials")
        parser.add_argument("--trials", type=int, default=None,
                            help="override trials per force target and per grasped object")
        parser.add_argument("--grasp-trials", type=int, default=None,
                            help="override trials per grasped object")
        parser.add_argument("--oracle-grasp-trials", type=int, default=None,
                            help="fewer grasp trials per object for the oracle upper bound")
        parser.add_argument("--detector", default="color",
                            help="the grasp's detector plugin (default color; 'truth' = the "
                            "sim's ground-truth poses, not a grasping score: the headline says "
                            "so)")
        parser.add_argument("--merge", nargs="+", default=None, metavar="REPORT_JSON",
                            help="instead of running, merge these runs' reports (folders or "
                            "report.json; runs stopped part-way are completed from their trial "
                            "logs) into --out")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_skills.experiments import reproduce
        from vpec_skills.experiments.common import EXPERIMENTS, ReproduceConfig

        if args.scene is not None and args.scene.endswith((".yaml", ".yml")) \
                and not Path(args.scene).exists():
            raise InvalidInputError(f"scene file {args.scene!r} does not exist")
        only = tuple(x.strip() for x in args.only.split(",") if x.strip()) if args.only \
            else EXPERIMENTS
        over = {"seed": args.seed, "scene": args.scene, "estimator": args.estimator,
                "variant": args.variant, "with_oracle": args.oracle,
                "experiments": only, "rate": args.rate, "latency": args.latency,
                "sense": args.sense, "detector": args.detector,
                "workers": args.workers}
        if args.trials is not None:
            if args.trials < 1:
                raise InvalidInputError(f"--trials must be at least 1, got {args.trials}")
            over.update(force_trials=args.trials, grasp_trials=args.trials,
                        extra={"clutter_scenes": args.trials})
        for name in ("grasp_trials", "oracle_grasp_trials"):
            v = getattr(args, name)
            if v is not None:
                if v < 1:
                    raise InvalidInputError(f"--{name.replace('_', '-')} must be at least 1")
                over[name] = v
        if args.model:
            pairs = []
            for item in args.model:
                g, sep, path = item.partition("=")
                if not sep or g not in ("tendon", "pneumatic") or not Path(path).is_file():
                    raise InvalidInputError(
                        f"--model {item!r}: expected tendon=PATH or pneumatic=PATH to a file")
                pairs.append((g, path))
            over["models"] = tuple(pairs)
        cfg = ReproduceConfig.preset(args.quick, **over)

        def log(msg: str) -> None:
            print(msg, file=sys.stderr, flush=True)

        if args.merge:
            missing = [p for p in args.merge
                       if not (Path(p).is_file() or (Path(p) / "report.json").is_file())]
            if missing:
                raise InvalidInputError(f"no such report: {', '.join(missing)}")
            doc = reproduce.merge(args.merge, args.out)
        else:
            try:
                doc = reproduce.run(cfg, args.out, show_progress=not args.json, log=log)
            except KeyboardInterrupt:
                return self._interrupted(args)
        if args.json:
            emit_json({k: doc[k] for k in ("headline", "timing_s", "estimators", "unavailable",
                                           "machine", "config")}
                      | {"report": str(Path(args.out) / "report.md")})
        else:
            print(reproduce.headline_text(doc))
            print(f"\nreport: {Path(args.out) / 'report.md'} (+ report.json, plots)")
        return 0

    @staticmethod
    def _interrupted(args: argparse.Namespace) -> int:
        """Keep an interrupted run: its report so far, ``CANCELLED`` (``INTERRUPTED``)."""
        from vpec_skills.cli import signals
        from vpec_skills.experiments import reproduce

        it = signals.current()
        out = Path(args.out)
        if not (out / "report.json").is_file():
            print(f"interrupted ({it.name}) before the first report was written",
                  file=sys.stderr)
            return it.exit_code
        doc = reproduce.keep_interrupted(out, it.name)
        if args.json:
            emit_json({k: doc.get(k) for k in ("status", "reason", "partial", "headline",
                                               "timing_s", "estimators", "config")}
                      | {"report": str(out / "report.md")})
        else:
            print(reproduce.headline_text(doc))
            print(f"\ninterrupted ({it.name}): the simulated robots were stopped; the report "
                  f"so far: {out / 'report.md'}", file=sys.stderr)
        return it.exit_code
