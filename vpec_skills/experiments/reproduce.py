"""``vpec reproduce``: the paper's four experiments in the simulated world, and their report.

1. estimation (Table I), 2. force control (Fig. 5), 3. spatial trajectory (Fig. 6),
4. grasping (Table II). The learned model (``vpecnet``, the bundled light models) is what is
evaluated; the ``oracle`` (ground-truth pressure) runs beside it as the upper bound. Everything is
loaded through the registry. The report is ``report.json`` (every trial) and ``report.md`` (the
tables, with the plots as PNGs beside it) under the output folder.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vpec_skills.data.journal import read_journal
from vpec_skills.experiments import clutter, estimation, force, grasping, trajectory
from vpec_skills.experiments.common import (
    EXPERIMENTS,
    TABLE_II,
    ReproduceConfig,
    estimator_available,
    learned_backend,
    stats,
)
from vpec_skills.utils import jsonable


def _machine() -> dict[str, Any]:
    from vpec_skills.bench import machine

    return machine()


def _code_version() -> str | None:
    """The git commit of the code that ran (with "+dirty" for uncommitted changes), if known."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, text=True,
                              capture_output=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, text=True, capture_output=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty.strip() else "")


def resolve_estimators(cfg: ReproduceConfig) -> tuple[list[str], dict[str, str]]:
    """The estimators that can run for the robot experiments (tendon gripper unless the scene
    says otherwise), and why any asked-for one cannot; the oracle stands in when none can."""
    gripper = "tendon"
    if cfg.scene:
        try:
            import yaml

            p = Path(cfg.scene)
            if p.suffix in (".yaml", ".yml") and p.exists():
                doc = yaml.safe_load(p.read_text()) or {}
                gripper = str(doc.get("gripper", gripper))
            elif cfg.scene.startswith("pneumatic"):
                gripper = "pneumatic"
        except (OSError, ValueError, yaml.YAMLError):
            pass
    ok: list[str] = []
    missing: dict[str, str] = {}
    for est in cfg.estimators():
        why = estimator_available(est, gripper, cfg.variant, cfg.models)
        if why is None:
            ok.append(est)
        else:
            missing[est] = why
    if not ok:
        ok = ["oracle"]
    return ok, missing


def run(cfg: ReproduceConfig, out_dir: str | Path | None = None, show_progress: bool = True,
        log: Any = None) -> dict[str, Any]:
    """Run the configured experiments; write the report when ``out_dir`` is given."""
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for stale in out.glob("trials_*.jsonl"):
            stale.unlink()
    t_start = time.perf_counter()
    estimators, missing = resolve_estimators(cfg)
    if "grasping" in cfg.experiments:
        grasping.check_detector(cfg)
    if "clutter" in cfg.experiments:
        grasping.check_detector(dataclasses.replace(cfg, grasp_objects=tuple(TABLE_II)))
    doc: dict[str, Any] = {
        "config": cfg.to_dict(),
        "machine": _machine(),
        "code": _code_version(),
        "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "estimators": estimators,
        "unavailable": missing,
        "timing_s": {},
    }
    if "vpecnet" in estimators:
        doc["vpecnet_backend"] = learned_backend(variant=cfg.variant, models=cfg.models)
    if out is not None:
        _write_json(out / "report.json", doc)
    logs = str(out) if out is not None else None
    runners = {
        "estimation": lambda: estimation.run(cfg, str(out) if out else None, show_progress),
        "force": lambda: force.run(cfg, estimators, show_progress, logs),
        "trajectory": lambda: trajectory.run(cfg, estimators, show_progress, logs),
        "grasping": lambda: grasping.run(cfg, estimators, show_progress, logs),
        "clutter": lambda: clutter.run(cfg, estimators, show_progress, logs),
    }
    # estimation after the robot experiments (they need only the tendon model, it needs both);
    # grasping last, the longest: a run stopped during it keeps the rest (see recover()).
    order = [n for n in ("force", "trajectory", "estimation", "grasping", "clutter")
             if n in cfg.experiments]
    for name in order:
        t0 = time.perf_counter()
        if log is not None:
            log(f"{name} ...")
        doc[name] = runners[name]()
        doc["timing_s"][name] = round(time.perf_counter() - t0, 1)
        if out is not None:
            _write_json(out / "report.json", doc)
    doc["timing_s"]["total"] = round(time.perf_counter() - t_start, 1)
    doc["finished"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    doc["headline"] = headline(doc)
    if out is not None:
        plots(doc, out)
        _write_json(out / "report.json", doc)
        (out / "report.md").write_text(markdown(doc))
    return doc


def recover(path: str | Path) -> dict[str, Any]:
    """A run's report, completed from its per-trial logs where it stopped before the end.

    ``path`` is a report folder or its report.json. Experiments that finished come from the
    report; one that was still running is rebuilt from ``trials_<experiment>_<estimator>.jsonl``
    and listed in ``partial`` (experiment -> trials done).
    """
    folder = Path(path)
    if folder.suffix == ".json":
        folder = folder.parent
    doc: dict[str, Any] = json.loads((folder / "report.json").read_text())
    kw: dict[str, Any] = {k: tuple(tuple(x) if isinstance(x, list) else x for x in v)
                          if isinstance(v, list) else v for k, v in doc["config"].items()}
    cfg = ReproduceConfig(**kw)
    summarisers: dict[str, Callable[[list[dict[str, Any]]], dict[str, Any]]] = {
        "force": lambda recs: force.summarise(recs, cfg.force_targets),
        "trajectory": trajectory.summarise,
        "grasping": lambda recs: grasping.summarise(recs, cfg.grasp_objects, 0),
    }
    for log in sorted(folder.glob("trials_*_*.jsonl")):
        name, est = log.stem.split("_", 2)[1:]
        if name in doc and est in doc[name]:
            continue
        recs = read_journal(log)[0]
        if not recs:
            continue
        doc.setdefault(name, {})[est] = {"trials": recs, "summary": summarisers[name](recs)}
        doc.setdefault("partial", {})[f"{name} [{est}]"] = len(recs)
    doc["headline"] = headline(doc)
    return doc


def keep_interrupted(out_dir: str | Path, signal_name: str) -> dict[str, Any]:
    """Write the report of a run stopped by a signal: what finished, the trials logged so far,
    ``status`` CANCELLED and ``reason`` INTERRUPTED."""
    out = Path(out_dir)
    doc = recover(out)
    doc.update(status="CANCELLED", reason="INTERRUPTED", interrupted={
        "signal": signal_name,
        "at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    })
    plots(doc, out)
    _write_json(out / "report.json", doc)
    (out / "report.md").write_text(markdown(doc))
    return doc


def _unique(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Trials once each: the same trial (same seed and condition) from a later run is dropped."""
    seen: set[str] = set()
    out = []
    for r in recs:
        key = json.dumps([r.get(k) for k in ("seed", "target", "mode", "object")], default=str)
        if "seed" in r and key in seen:
            continue
        seen.add(key)
        out.append(r)
    return out


def _summarise(name: str, recs: list[dict[str, Any]], docs: list[dict[str, Any]]
               ) -> dict[str, Any]:
    if name == "force":
        targets = tuple(dict.fromkeys(t for d in docs for t in d["config"]["force_targets"]))
        return force.summarise(recs, targets)
    if name == "grasping":
        objects = tuple(dict.fromkeys(o for d in docs for o in d["config"]["grasp_objects"]))
        return grasping.summarise(recs, objects, 0)
    return trajectory.summarise(recs)


def merge(paths: list[str | Path], out_dir: str | Path) -> dict[str, Any]:
    """Combine the reports of several runs (e.g. the learned model's and the oracle's, run as
    separate processes, or runs with different seeds) into one: per experiment and estimator
    the trials are pooled and summarised again; a trial repeated by a later run (same seed and
    condition) is dropped, so list the run to keep first. Runs stopped part-way are completed
    from their trial logs (:func:`recover`); estimation comes from the first run that has it."""
    docs = [recover(p) for p in paths]
    if not docs:
        raise ValueError("nothing to merge")
    doc: dict[str, Any] = {k: v for k, v in docs[0].items()
                           if k not in ("headline", "plots", *EXPERIMENTS)}
    doc["merged_from"] = [str(p) for p in paths]
    doc["runs"] = [{"config": d["config"], "started": d.get("started"), "code": d.get("code"),
                    "finished": d.get("finished"), "timing_s": d.get("timing_s")} for d in docs]
    doc["estimators"] = list(dict.fromkeys(e for d in docs for e in d.get("estimators", [])))
    doc["unavailable"] = {k: v for d in docs for k, v in d.get("unavailable", {}).items()
                          if k not in doc["estimators"]}
    doc["finished"] = max(str(d.get("finished", "")) for d in docs)
    doc["timing_s"] = {f"run {i + 1}": d.get("timing_s", {}).get("total")
                       or sum(d.get("timing_s", {}).values()) for i, d in enumerate(docs)}
    partial = {f"run {i + 1}: {k}": v for i, d in enumerate(docs)
               for k, v in d.get("partial", {}).items()}
    if partial:
        doc["partial"] = partial
    for name in EXPERIMENTS:
        parts = [d[name] for d in docs if name in d]
        if not parts:
            continue
        if name == "estimation":
            doc[name] = next((p for p in parts if any(g.get("metrics") for g in
                                                      p.get("grippers", {}).values())), parts[0])
            continue
        merged: dict[str, Any] = {}
        for p in parts:
            for est, res in p.items():
                merged.setdefault(est, []).extend(res["trials"])
        doc[name] = {est: {"trials": (u := _unique(recs)), "summary": _summarise(name, u, docs)}
                     for est, recs in merged.items()}
    doc["headline"] = headline(doc)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for p in paths:
        folder = Path(p) if Path(p).is_dir() else Path(p).parent
        for png in folder.glob("results_estimation_*.png"):
            (out / png.name).write_bytes(png.read_bytes())
    plots(doc, out)
    _write_json(out / "report.json", doc)
    (out / "report.md").write_text(markdown(doc))
    return doc


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1, default=jsonable))
    tmp.replace(path)


def plots(doc: dict[str, Any], out: Path) -> dict[str, str]:
    """Write the figures; returns name -> file name."""
    made: dict[str, str] = {}
    if doc.get("force"):
        force.plot(doc["force"], str(out / "results_force.png"))
        made["force"] = "results_force.png"
    if doc.get("trajectory"):
        trajectory.plot(doc["trajectory"], str(out / "results_trajectory.png"))
        made["trajectory"] = "results_trajectory.png"
    if doc.get("grasping"):
        grasping.plot(doc["grasping"], str(out / "results_grasping.png"))
        made["grasping"] = "results_grasping.png"
    doc["plots"] = made
    return made


def _rates(cfg: dict[str, Any]) -> str:
    from vpec_skills.experiments.common import DEFAULT_RATES

    if cfg.get("rate"):
        return f"{cfg['rate']:g} Hz"
    return ", ".join(f"{k} {v:g} Hz" for k, v in DEFAULT_RATES.items() if k != "estimation")


def _latency(doc: dict[str, Any]) -> str:
    """The frame-to-command latencies the robot experiments' trials ran with, in words."""
    seen: dict[str, set[float]] = {}
    for exp in ("force", "trajectory", "grasping"):
        for res in (doc.get(exp) or {}).values():
            for rec in res.get("trials", []) if isinstance(res, dict) else []:
                lat = rec.get("latency_s")
                if isinstance(lat, (int, float)):
                    seen.setdefault(exp, set()).add(round(1000 * lat))
    if not seen:
        return "not recorded"
    return ", ".join(f"{e} {'/'.join(str(v) for v in sorted(ms))} ms" for e, ms in seen.items())


def _pct(x: Any) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def _n(x: Any, fmt: str = ".2f", scale: float = 1.0) -> str:
    return "-" if x is None else format(x * scale, fmt)


def headline(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per (experiment, estimator): the number that matters and the goal."""
    rows: list[dict[str, Any]] = []
    for g, e in doc.get("estimation", {}).get("grippers", {}).items():
        m = e.get("metrics")
        rows.append({"experiment": f"estimation ({g})", "estimator": "vpecnet",
                     "value": (f"temporal {_pct(m['temporal_accuracy'])}, contact IoU "
                               f"{_pct(m['contact_iou'])}, volumetric IoU "
                               f"{_pct(m['volumetric_iou'])}, MAE {m['mae_pa']:.1f} Pa")
                     if m else f"unavailable: {e.get('reason', e.get('errors'))}",
                     "goal": "paper Table I", "meets": None})
    for est, r in doc.get("force", {}).items():
        s = r["summary"]
        worst = max((v["mae"] for v in s["per_target"].values()
                     if v["target"] >= 1 and v["mae"] is not None), default=None)
        rows.append({"experiment": "force control", "estimator": est,
                     "value": f"MAE 1-5 N {_n(s['mae_1_to_5'])} N (worst target {_n(worst)} N)",
                     "goal": "MAE <= 0.3 N per target 1-5 N", "meets": s["meets_goal"]})
    for est, r in doc.get("trajectory", {}).items():
        s = r["summary"]
        ol, cl = s["per_mode"]["open_loop"], s["per_mode"]["ibvs"]
        rows.append({"experiment": "trajectory", "estimator": est,
                     "value": (f"RMS open loop {_n(ol['rms_m'], '.1f', 1000)} mm, IBVS "
                               f"{_n(cl['rms_m'], '.1f', 1000)} mm (max "
                               f"{_n(cl['max_m'], '.1f', 1000)} mm), IBVS completed "
                               f"{_pct(cl['completed'])}"),
                     "goal": "IBVS RMS <= 3 mm and < 1/3 open loop", "meets": s["meets_goal"]})
    for est, r in doc.get("grasping", {}).items():
        s = r["summary"]
        truth = "truth" in s.get("detectors", [])
        rows.append({"experiment": "grasping", "estimator": est,
                     "value": (("ground-truth detection (truth detector), not a camera: "
                                if truth else "")
                               + f"{s['successes']}/{s['trials']} ("
                               f"{s.get('first_close_successes', s['successes'])} on the "
                               "first close)"),
                     "goal": ("(not a grasping score: ground-truth detection)" if truth else
                              ">= 105/110 (paper 102/110)" if s["goal"] else "(reduced run)"),
                     "meets": None if truth else s["meets_goal"]})
    for est, r in doc.get("clutter", {}).items():
        s = r["summary"]
        truth = "truth" in s.get("detectors", [])
        rows.append({"experiment": "clutter", "estimator": est,
                     "value": (("ground-truth detection (truth detector), not a camera: "
                                if truth else "")
                               + f"{s['successes']}/{s['scenes']} named objects held, the "
                               "others left"),
                     "goal": ("(not a grasping score: ground-truth detection)" if truth else
                              f">= {clutter.GOAL_SUCCESSES}/{clutter.SCENES}" if s["goal"]
                              else "(reduced run)"),
                     "meets": None if truth else s["meets_goal"]})
    return rows


def headline_text(doc: dict[str, Any]) -> str:
    """The headline table as plain text."""
    rows = doc.get("headline") or headline(doc)
    lines = [f"{'experiment':<24} {'estimator':<9} {'meets':<5}  result  [goal]"]
    for r in rows:
        meets = {True: "yes", False: "NO", None: "-"}[r["meets"]]
        lines.append(f"{r['experiment']:<24} {r['estimator']:<9} {meets:<5}  {r['value']}  "
                     f"[{r['goal']}]")
    for est, why in doc.get("unavailable", {}).items():
        lines.append(f"(estimator {est} unavailable: {why})")
    return "\n".join(lines)


def markdown(doc: dict[str, Any]) -> str:
    """The report as markdown (plots referenced by file name, beside it)."""
    cfg, m = doc["config"], doc["machine"]
    L: list[str] = []
    L.append("# vpec reproduce: the paper's experiments in the simulated world\n")
    kind = "quick (reduced)" if cfg["quick"] else "full"
    if doc.get("runs"):
        kind = f"merged from {len(doc['runs'])} runs (listed below; the first one's settings)"
    L.append(f"- run: {kind}, seed {cfg['seed']}, "
             f"scene {cfg['scene'] or 'per-experiment presets'}, camera rate "
             f"{_rates(cfg)}, command latency {_latency(doc)}, "
             f"{cfg['width']}x{cfg['height']}, view {cfg['view']}, workers {cfg['workers']}")
    models = ", ".join(f"{g}: {p}" for g, p in cfg.get("models") or ()) or "bundled"
    L.append(f"- estimators: {', '.join(doc['estimators']) or 'none'} "
             f"(vpecnet = {cfg['variant']} models: {models}, on "
             f"{doc.get('vpecnet_backend') or 'torch'}; oracle = ground truth, upper bound)")
    for est, why in doc.get("unavailable", {}).items():
        L.append(f"- **{est} unavailable**: {why}")
    L.append(f"- machine: {m.get('cpu')}, {m.get('cores')} cores, python {m.get('python')}, "
             f"torch {m.get('torch')}; code {doc.get('code') or '?'}")
    L.append(f"- started {doc['started']}, finished {doc.get('finished', '?')}; wall time "
             + ", ".join(f"{k} {v:.0f} s" for k, v in doc["timing_s"].items()))
    for i, r in enumerate(doc.get("runs", [])):
        c = r["config"]
        L.append(f"- run {i + 1}: estimator {c['estimator']}, experiments "
                 f"{', '.join(c['experiments'])}, grasp trials/object {c['grasp_trials']}, "
                 f"seed {c['seed']}, workers {c['workers']}, code {r.get('code') or '?'}, "
                 f"{r.get('started')} - {r.get('finished')}")
    if doc.get("interrupted"):
        L.append(f"- **interrupted** by {doc['interrupted']['signal']} at "
                 f"{doc['interrupted']['at']}: {doc['status']} ({doc['reason']})")
    for k, v in doc.get("partial", {}).items():
        L.append(f"- **stopped part-way**: {k}: only {v} trials finished (summarised as they are)")
    L.append("\n## Headline\n")
    L.append("| experiment | estimator | result | goal | met |")
    L.append("|---|---|---|---|---|")
    for r in doc.get("headline", []):
        met = {True: "yes", False: "**no**", None: "-"}[r["meets"]]
        L.append(f"| {r['experiment']} | {r['estimator']} | {r['value']} | {r['goal']} | {met} |")
    if "estimation" in doc:
        L += _md_estimation(doc["estimation"])
    if "force" in doc:
        L += _md_force(doc["force"], doc.get("plots", {}).get("force"))
    if "trajectory" in doc:
        L += _md_trajectory(doc["trajectory"], doc.get("plots", {}).get("trajectory"))
    if "grasping" in doc:
        L += _md_grasping(doc["grasping"], doc.get("plots", {}).get("grasping"))
    if "clutter" in doc:
        L += _md_clutter(doc["clutter"])
    return "\n".join(L) + "\n"


def _md_clutter(c: dict[str, Any]) -> list[str]:
    L = ["\n## 5. Beyond Table II: a cluttered table\n",
         "Three to five of the eleven objects together, some touching; the named one is picked "
         f"and held 5 s, no other moved more than {clutter.MAX_DISTURBANCE * 100:.0f} cm.\n",
         "| estimator | held, others left | failure reasons |", "|---|---|---|"]
    for est, r in c.items():
        s = r["summary"]
        why = ", ".join(f"{k} x{n}" for k, n in s["failures"].items()) or "-"
        L.append(f"| {est} | {s['successes']}/{s['scenes']} | {why} |")
    return L


def _md_estimation(e: dict[str, Any]) -> list[str]:
    L = ["\n## 1. Estimation (Table I)\n",
         "Held-out simulated sequences (seeds disjoint from training), one random rig camera and "
         "lighting each; metrics in VPEC's evaluation region (sensor box x 1.1), contact at "
         "1 kPa, dataset-level sums. The oracle is the ground truth itself (100 %, MAE 0).\n",
         "| gripper | source | frames | temporal acc. | contact IoU | volumetric IoU | MAE (Pa) |",
         "|---|---|---|---|---|---|---|"]
    for g, entry in e.get("grippers", {}).items():
        mm = entry.get("metrics")
        if mm:
            L.append(f"| {g} | vpecnet (sim) | {int(mm['frames'])} | "
                     f"{_pct(mm['temporal_accuracy'])} | {_pct(mm['contact_iou'])} | "
                     f"{_pct(mm['volumetric_iou'])} | {mm['mae_pa']:.1f} |")
        else:
            L.append(f"| {g} | vpecnet (sim) | - | unavailable: "
                     f"{entry.get('reason') or entry.get('errors')} | | | |")
        p = e.get("paper", {}).get(g)
        if p:
            L.append(f"| {g} | paper (real) | | {_pct(p['temporal_accuracy'])} | "
                     f"{_pct(p['contact_iou'])} | {_pct(p['volumetric_iou'])} | {p['mae_pa']} |")
    for g, entry in e.get("grippers", {}).items():
        if entry.get("example"):
            L.append(f"\n![{g} example]({entry['example']})")
    return L


def _md_force(f: dict[str, Any], png: str | None) -> list[str]:
    L = ["\n## 2. Force control (Fig. 5)\n",
         "MakeContact from 3-5 cm above the sensor, one camera; the true force is read on the "
         "frame the skill reports its target (0 N = the frame it first reports contact). MAE "
         "over the trials that reported the target; trials that failed are counted apart.\n"]
    for est, r in f.items():
        L.append(f"\n**{est}** (goal MAE <= 0.3 N for 1-5 N: "
                 f"{'met' if r['summary']['meets_goal'] else 'not met'})\n")
        L.append("| target (N) | reported/trials | true force mean ± std (N) | MAE (N) | "
                 "bias (N) | reported with no true contact | failures |")
        L.append("|---|---|---|---|---|---|---|")
        for v in r["summary"]["per_target"].values():
            gf = v["gt_force"]
            L.append(f"| {v['target']:g} | {v['reported']}/{v['trials']} | "
                     f"{_n(gf['mean'])} ± {_n(gf['std'])} | {_n(v['mae'])} | {_n(v['bias'])} | "
                     f"{v.get('no_true_contact', '-')} | {', '.join(v['failures']) or '-'} |")
    if png:
        L.append(f"\n![force]({png})")
    return L


def _md_trajectory(t: dict[str, Any], png: str | None) -> list[str]:
    L = ["\n## 3. Spatial trajectory (Fig. 6)\n",
         "An 8 cm square (quick: smaller) traced in contact with the closed fingertips (one "
         "contact) at 2 N, open loop vs IBVS on the estimated contact (fingertip peak mean); the "
         "true path is the ground-truth centre of pressure, errors are its distances to the "
         "square on the surface, anchored where tracing started.\n",
         "| estimator | mode | runs ok | RMS (mm) | max (mm) | RMS vs the skill's own path (mm) "
         "| completed | failures |",
         "|---|---|---|---|---|---|---|---|"]
    for est, r in t.items():
        for mode, v in r["summary"]["per_mode"].items():
            own = [x.get("rms_vs_skill_path_m") for x in r["trials"] if x.get("mode") == mode]
            L.append(f"| {est} | {mode} | {v['succeeded']}/{v['runs']} | "
                     f"{_n(v['rms_m'], '.1f', 1000)} | {_n(v['max_m'], '.1f', 1000)} | "
                     f"{_n(stats(own)['mean'], '.1f', 1000)} | "
                     f"{_pct(v['completed'])} | {', '.join(v['failures']) or '-'} |")
    dist = stats([x.get("skill_path_distortion_m") for r in t.values() for x in r["trials"]])
    worst = dist["max"]
    if worst is not None and worst > 5e-4:
        L.append(f"\nThe skill's own path is the square projected into the image and shifted "
                 f"there, which perspective bends by up to {worst * 1000:.1f} mm "
                 "from the true square; the first RMS column judges against the true square.")
    if png:
        L.append(f"\n![trajectory]({png})")
    return L


def _md_grasping(g: dict[str, Any], png: str | None) -> list[str]:
    ests = list(g)
    L = ["\n## 4. Grasping (Table II)\n",
         "Plain table (no sensor); each trial the object lies at a random position (a 4 x 3 cm "
         "region 1.5-4.5 cm in front of the gripper, on the camera's side) and orientation; "
         "success = held 5 s and the world agrees it is held; an actuator over its effort limit "
         "= failure.\n",
         "| object | L x W x H (mm) | paper | " + " | ".join(ests) + " | failure reasons |",
         "|---|---|---|" + "---|" * len(ests) + "---|"]
    objs = list(g[ests[0]]["summary"]["per_object"]) if ests else []
    for o in objs:
        cells, reasons = [], []
        for est in ests:
            v = g[est]["summary"]["per_object"][o]
            cells.append(f"{v['successes']}/{v['trials']}")
            if v["failures"]:
                reasons.append(f"{est}: " + ", ".join(f"{k} x{n}" for k, n in
                                                       v["failures"].items()))
        p = g[ests[0]]["summary"]["per_object"][o]
        L.append(f"| {o.replace('_', ' ')} | {p['dims_mm']} | {p['paper']}/10 | "
                 + " | ".join(cells) + f" | {'; '.join(reasons) or '-'} |")
    tot = [f"{g[e]['summary']['successes']}/{g[e]['summary']['trials']}" for e in ests]
    L.append("| **total** | | 102/110 | " + " | ".join(tot) + " | |")
    first = [f"{g[e]['summary'].get('first_close_successes', g[e]['summary']['successes'])}"
             f"/{g[e]['summary']['trials']}" for e in ests]
    L.append("| of them on the first close | | | " + " | ".join(first) + " | |")
    dets = sorted({d for e in ests for d in g[e]["summary"].get("detectors", [])})
    if dets:
        L.append(f"\nDetector: {', '.join(dets)}.")
    if png:
        L.append(f"\n![grasping]({png})")
    return L
