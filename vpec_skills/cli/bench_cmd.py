"""``vpec bench``: measure the estimator, the control loop and the simulated world."""

from __future__ import annotations

import argparse
from typing import Any

from vpec_skills.cli.base import Command, add_json_flag, emit_json

TARGETS = ("estimator", "loop", "sim", "all", "soak", "rig", "remote")


class BenchCommand(Command):
    """Benchmark the estimator, the control loop's overhead and the simulated world; `soak`
    runs a skill hundreds of times in one process and reports what grows (memory, files,
    threads), exiting 1 when a growth passes its bound; `rig` times a whole MakeContact on the
    fake rig; `remote` the latency a served estimator adds on localhost."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("target", nargs="?", default="all", choices=TARGETS)
        parser.add_argument("-n", "--repeat", dest="n", type=int, default=None,
                            help="iterations (default per target)")
        parser.add_argument("--width", type=int, default=480)
        parser.add_argument("--height", type=int, default=384)
        parser.add_argument("--threads", type=int, default=None, help="torch CPU threads")
        parser.add_argument("--device", default=None, help="torch device (default: cuda if any)")
        parser.add_argument("--scene", default=None, help="sim scene for the sim benchmark")
        parser.add_argument("--rig", choices=("spring", "sim"), default="spring",
                            help="soak: the scripted spring rig or the simulated world")
        parser.add_argument(
            "--variants", default="full,light", help="estimator variants, comma-separated"
        )
        parser.add_argument(
            "--models", default="tendon", help="estimator models, comma-separated: bundled "
            "ones by gripper or checkpoint paths (e.g. tendon,pneumatic)"
        )
        parser.add_argument(
            "--backends", default="", help="estimator backends timed side by side, "
            "comma-separated (torch,onnxruntime,openvino); default: the estimator's own (auto)"
        )
        parser.add_argument("--estimator", default="fake",
                            help="remote: the estimator to serve (default fake)")
        parser.add_argument("--opt", action="append", metavar="KEY=VALUE",
                            help="remote: an option of that estimator (repeatable)")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_skills import bench

        if args.n is not None and args.n < 1:
            from vpec_skills.errors import InvalidInputError

            raise InvalidInputError(f"-n must be at least 1, got {args.n}")
        if args.target == "soak":
            return _soak(args)
        if args.target == "remote":
            return _remote(args)
        doc: dict[str, Any] = {"machine": bench.machine()}
        if args.target == "rig":
            doc["rig"] = bench.bench_rig(args.n or 20)
        todo = ("estimator", "loop", "sim") if args.target == "all" else (args.target,)
        if "sim" in todo:
            doc["sim"] = bench.bench_sim(args.n or 100, args.width, args.height, args.scene)
        if "loop" in todo:
            doc["loop"] = bench.bench_loop(args.n or 500)
        if "estimator" in todo:
            variants = tuple(v for v in args.variants.split(",") if v)
            models = tuple(m for m in args.models.split(",") if m)
            backends = tuple(b for b in args.backends.split(",") if b)
            doc["estimator"] = bench.bench_estimator(
                variants, args.n or 20, args.width, args.height, args.threads, args.device,
                models, backends,
            )
        if args.json:
            emit_json(doc)
        else:
            _print(doc)
        return 0


def _print(doc: dict[str, Any]) -> None:
    m = doc["machine"]
    print(f"machine: {m['cpu']}, {m['cores']} cores, python {m['python']}, torch {m.get('torch')}, "
          f"onnxruntime {m.get('onnxruntime')}, openvino {m.get('openvino')}")
    rows: list[tuple[str, dict[str, Any]]] = []
    if "sim" in doc:
        sim = doc["sim"]
        rows.append((f"sim step+render+GT {sim['width']}x{sim['height']}", sim))
    if "loop" in doc:
        rows.append(("control loop (no network)", doc["loop"]))
    if "rig" in doc:
        rows.append((f"MakeContact on the fake rig ({doc['rig']['frames_per_run']} frames)",
                     doc["rig"]))
    for k, v in doc.get("estimator", {}).items():
        if isinstance(v, dict) and "error" in v:
            print(f"estimator {k}: {v['error']}")
        elif isinstance(v, dict):
            size = "x".join(str(d) for d in v.get("input_size", []))
            rows.append((f"estimator {k} {size} ({v.get('device')}, {v.get('backend')})", v))
            rows += [(f"  {stage}", r) for stage, r in v.get("stages", {}).items()]
    print(f"{'what':<52} {'fps':>8} {'p50 ms':>8} {'p90 ms':>8} {'p99 ms':>8}")
    for name, r in rows:
        print(
            f"{name:<52} {r['fps']:8.1f} {r['p50_ms']:8.2f} {r['p90_ms']:8.2f} {r['p99_ms']:8.2f}"
        )


def _remote(args: argparse.Namespace) -> int:
    from vpec_skills.bench_remote import ENCODINGS, bench_remote
    from vpec_skills.cli.base import parse_options

    doc = bench_remote(args.estimator, parse_options(args.opt), args.n or 200, args.width,
                       args.height)
    if args.json:
        emit_json(doc)
        return 0
    m = doc["machine"]
    print(f"machine: {m['cpu']}, {m['cores']} cores, python {m['python']}")
    print(f"{args.estimator} {doc['width']}x{doc['height']}, served on localhost")
    print(f"{'what':<22} {'fps':>8} {'p50 ms':>8} {'p90 ms':>8} {'+p50 ms':>8} {'+p90 ms':>8}"
          f" {'bytes':>9}")
    for name in ("local", *ENCODINGS):
        r = doc[name]
        added = (f"{r['added_p50_ms']:8.2f} {r['added_p90_ms']:8.2f} {r['frame_bytes']:9d}"
                 if name != "local" else f"{'':8} {'':8} {'':9}")
        print(f"{name:<22} {r['fps']:8.1f} {r['p50_ms']:8.2f} {r['p90_ms']:8.2f} {added}")
    return 0


def _soak(args: argparse.Namespace) -> int:
    from vpec_skills import bench

    doc = bench.soak(args.n or 500, args.rig)
    if args.json:
        emit_json(doc)
    else:
        m, g = doc["machine"], doc["growth"]
        print(f"machine: {m['cpu']}, {m['cores']} cores, python {m['python']}")
        print(f"soak: {doc['runs']} MakeContact runs on the {doc['rig']} rig in {doc['wall_s']} s "
              f"({doc['frames']} frames, {doc['threads_started']} threads started, "
              f"peak {doc['peak_threads']:.0f} at once); outcomes {doc['outcomes']}")
        for k, unit in (("live_mb", "MB in use"), ("rss_mb", "MB resident"),
                        ("fds", "open files"), ("threads", "threads")):
            if k in g:
                bound = doc["bounds"].get(k)
                print(f"  {unit:<12} {doc['start'][k]:9.1f} -> {doc['end'][k]:9.1f} "
                      f"(growth {g[k]:+.1f}" + (f", bound {bound:+.1f})" if bound is not None
                                                else ", not bounded)"))
        print("within bounds" if doc["within_bounds"] else "OUT OF BOUNDS")
    return 0 if doc["within_bounds"] else 1
