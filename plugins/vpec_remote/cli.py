"""``vpec serve estimator``: serve any estimator plugin to ``remote`` estimators elsewhere."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from types import FrameType

from vpec_skills.cli.base import Command, parse_options
from vpec_skills.errors import InvalidInputError


class ServeCommand(Command):
    """Serve an estimator over ZeroMQ, for `load_estimator("remote", address=...)` on a robot."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="what", required=True)
        p = sub.add_parser("estimator", help="serve a pressure estimator")
        p.add_argument("--estimator", default="vpecnet", help="estimator plugin (default vpecnet)")
        p.add_argument("--model", help="the estimator's model option (vpecnet: tendon, "
                       "pneumatic, untrained or a checkpoint path)")
        p.add_argument("--opt", action="append", metavar="KEY=VALUE",
                       help="another estimator option (repeatable), e.g. variant=full")
        p.add_argument("--bind", required=True,
                       help="ZeroMQ endpoint, e.g. tcp://0.0.0.0:5555 (port * picks a free one)")
        p.add_argument("--max-mb", type=float, default=64.0,
                       help="largest message accepted, MiB (default 64)")

    def run(self, args: argparse.Namespace) -> int:
        from vpec_remote.server import EstimatorServer
        from vpec_skills.registry import load_estimator

        if args.estimator == "remote":
            raise InvalidInputError("serving the remote estimator would only forward frames")
        options = parse_options(args.opt)
        if args.model is not None:
            options["model"] = args.model
        stop = threading.Event()

        def _stop(signum: int, frame: FrameType | None) -> None:
            stop.set()

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _stop)
        with load_estimator(args.estimator, **options) as est:
            server = EstimatorServer(est, args.bind, args.estimator, int(args.max_mb * 2**20))
            try:
                print(f"serving {args.estimator} on {server.address}", flush=True)
                server.serve(stop)
            finally:
                server.close()
        print(f"served {server.served} frames, refused {server.refused} messages, "
              f"{server.superseded} frames superseded", file=sys.stderr)
        return 0
