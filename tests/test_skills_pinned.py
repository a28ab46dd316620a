"""Pins what GraspSmallObject, TracePath and ProbeJacobian do, frame by frame, on the fake world.

Each scenario runs one skill (success and each way out: contact lost, child failure, timeout,
cancel, bad input, ...) and records the phase it reported after every tick, its result (status,
reason, message, metrics, children), every command it sent and every telemetry row. The
records are compared with ``tests/data/skills_pinned.json``, written from the code before the
skills were rebuilt on one composition contract (issue #29), so the rebuild is shown to change
nothing a caller sees. Floats are compared at 10 significant digits.

One change is deliberate: ProbeJacobian used to report a single phase, "probe", for its two
measurements; it now names them (``measure_at_rest``, ``measure_moved``). The records map those
names back to "probe" (:func:`_old_label`), so everything else is still compared as it was, and
:func:`test_probe_phases_name_its_measurements` checks the new names.

Beside the fake world, a few short scenarios on the MuJoCo sim with its oracle estimator are
pinned in ``tests/data/skills_pinned_sim.json`` (floats there at 6 significant digits, with one
digest per telemetry row so a diff names the first tick that changed).

A missing golden file, or a scenario missing from it, fails. A changed record fails with a diff
of every changed field (and the first tick where the per-tick fields part). Regenerate only when
a behaviour change is intended, and say why in the commit:
``python tests/test_skills_pinned.py --regen [--sim] [NAME ...]`` prints that diff for every
scenario it rewrites.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest
from vpec_fake import FakeWorld, make_context

from vpec_skills.cli.run_cmd import default_scene
from vpec_skills.faults import FaultyDriver
from vpec_skills.interfaces import ObjectDetector, RobotDriver
from vpec_skills.skills import (
    GraspSmallObject,
    MakeContact,
    ProbeJacobian,
    Safety,
    Skill,
    SkillContext,
    Status,
    TracePath,
    square,
)
from vpec_skills.types import Detection, Frame, Joint

GOLDEN = Path(__file__).parent / "data" / "skills_pinned.json"
GOLDEN_SIM = Path(__file__).parent / "data" / "skills_pinned_sim.json"
REGEN = "python tests/test_skills_pinned.py --regen"
KIN = ((1000.0, 0.0), (0.0, 1000.0))
MAX_TICKS = 20000

Hook = Callable[[Skill[Any], FakeWorld, int], None]
PROBE_PHASES = ("measure_at_rest", "measure_moved")
"""ProbeJacobian's phases since issue #29; before, it reported "probe" for both."""


def _old_label(phase: str | None) -> str | None:
    """A phase as the code before issue #29 named it."""
    return "probe" if phase in PROBE_PHASES else phase


def _norm(x: Any, digits: int = 10) -> Any:
    """Floats at ``digits`` significant digits (NaN and infinities as strings), containers
    recursively."""
    if isinstance(x, bool) or x is None or isinstance(x, int | str):
        return x
    if isinstance(x, float):
        return repr(x) if not math.isfinite(x) else float(f"{x:.{digits}g}")
    if isinstance(x, dict):
        return {str(k): _norm(v, digits) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_norm(v, digits) for v in x]
    if hasattr(x, "item"):
        return _norm(x.item(), digits)
    return str(x)


def _digest(x: Any, digits: int = 10, n: int = 16) -> str:
    text = json.dumps(_norm(x, digits), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:n]


def _runs(seq: list[Any]) -> list[list[Any]]:
    """Run-length encoding: [[value, count], ...]."""
    out: list[list[Any]] = []
    for v in seq:
        if out and out[-1][0] == v:
            out[-1][1] += 1
        else:
            out.append([v, 1])
    return out


def _drive(
    make: Callable[[], Skill[Any]],
    world: FakeWorld | None = None,
    hook: Hook | None = None,
    before: Callable[[SkillContext], None] | None = None,
    **world_kw: Any,
) -> dict[str, Any]:
    """Run a skill to its end by ticking, and record everything a caller can see."""
    w, d, ctx = make_context(world, **world_kw)
    if before is not None:
        before(ctx)
    row0, cmd0 = len(ctx.trace), len(d.commands)
    sk = make()
    sk.start(ctx)
    phases, n = _tick_to_end(sk, None if hook is None else lambda i: hook(sk, w, i))
    rows = [{**row, "phase": _old_label(row["phase"])} if "phase" in row else row
            for row in ctx.trace[row0:]]
    rec: dict[str, Any] = _norm({
        **_seen(sk, [_old_label(ph) for ph in phases], n, rows, d.commands[cmd0:]),
        "stops": w.stops,
        "limits_after": d.effort_limits(),
    })
    return rec


def _tick_to_end(sk: Skill[Any], before_tick: Callable[[int], None] | None = None
                 ) -> tuple[list[str], int]:
    """Tick a started skill until it ends (``before_tick(n)`` ahead of tick ``n``, which may
    end it): the phase it reported at the start and after every tick, and the ticks run."""
    phases = [sk.phase]
    n = 0
    while sk.status is Status.RUNNING and n < MAX_TICKS:
        if before_tick is not None:
            before_tick(n)
        if sk.status is not Status.RUNNING:
            break
        sk.tick()
        n += 1
        phases.append(sk.phase)
    assert sk.result is not None, "the skill did not finish"
    return phases, n


def _seen(sk: Skill[Any], phases: Sequence[str | None], ticks: int,
          rows: list[dict[str, Any]], cmds: list[tuple[str, str, float]], digits: int = 10
          ) -> dict[str, Any]:
    """What a caller sees of a finished skill: its result, the phases it reported, its
    telemetry ``rows`` and the commands ``cmds`` it sent (digests at ``digits`` significant
    digits)."""
    r = sk.result
    assert r is not None
    per_joint: dict[str, int] = {}
    for kind, joint, _v in cmds:
        per_joint[f"{kind}:{joint}"] = per_joint.get(f"{kind}:{joint}", 0) + 1
    return {
        "status": str(r.status),
        "reason": str(r.reason),
        "message": r.message.splitlines()[0] if r.message else r.message,
        "metrics": r.metrics,
        "duration": r.duration,
        "children": [c.to_dict() for c in r.children],
        "ticks": ticks,
        "phases": _runs(list(phases)),
        "trace_phases": _runs([f"{row.get('skill')}:{row.get('phase')}" for row in rows]),
        "trace_rows": len(rows),
        "trace_digest": _digest(rows, digits),
        "result_trace_rows": len(r.trace),
        "commands": len(cmds),
        "commands_per_joint": dict(sorted(per_joint.items())),
        "commands_digest": _digest(cmds, digits),
        "last_commands": [list(c) for c in cmds[-4:]],
    }


def _at_phase(phase: str, after: int = 0, then: Callable[[Skill[Any], FakeWorld], None]
              | None = None) -> Hook:
    """A hook that acts once, ``after`` ticks into the first time the skill reports ``phase``."""
    state = {"seen": -1, "done": False}

    def hook(sk: Skill[Any], w: FakeWorld, n: int) -> None:
        if state["done"] or _old_label(sk.phase) != phase:
            return
        if state["seen"] < 0:
            state["seen"] = n
        if n - state["seen"] >= after:
            state["done"] = True
            assert then is not None
            then(sk, w)

    return hook


def _lift_table(sk: Skill[Any], w: FakeWorld) -> None:
    w.tip_length = 0.0


def _cancel(sk: Skill[Any], w: FakeWorld) -> None:
    sk.cancel()


def _drop(sk: Skill[Any], w: FakeWorld) -> None:
    w.held = False


def _grasp(**kw: Any) -> Callable[[], Skill[Any]]:
    args: dict[str, Any] = {"force": 2.0, "radius": 3.0, "lift_height": 0.03, "hold_time": 1.0}
    args.update(kw)
    return lambda: GraspSmallObject(**args)


def _trace(**kw: Any) -> Callable[[], Skill[Any]]:
    args: dict[str, Any] = {"waypoints": square(0.02), "units": "m", "force": 2.0,
                            "point": "fingertips", "jacobian": KIN}
    args.update(kw)
    return lambda: TracePath(**args)


def _probe(**kw: Any) -> Callable[[], Skill[Any]]:
    args: dict[str, Any] = {"point": "fingertips", "force": 2.0}
    args.update(kw)
    return lambda: ProbeJacobian(**args)


def _touch(ctx: SkillContext) -> None:
    assert MakeContact(target_force=2.0).run(ctx).succeeded


class _Broken(ObjectDetector):
    """A detector that raises: the skill must end INTERNAL_ERROR with the robot stopped."""

    def detect(self, frame: Frame) -> list[Detection]:
        raise RuntimeError("detector crashed")


class _PushingTips(FakeWorld):
    """Closing fingertips dip toward the table, so an unpaced close overloads the lift."""

    def tip_z(self) -> float:
        return super().tip_z() - 0.6 * max(0.0, 0.030 - self.aperture)


SCENARIOS: dict[str, Callable[[], dict[str, Any]]] = {
    # GraspSmallObject
    "grasp_probed": lambda: _drive(_grasp(hold_time=2.0), friction=0.8, base_scale=0.9),
    "grasp_known_jacobian": lambda: _drive(_grasp(jacobian=KIN)),
    "grasp_kinematic": lambda: _drive(_grasp(jacobian="kinematic", open_aperture=0.03)),
    "grasp_no_object": lambda: _drive(_grasp(), object_xy=None),
    "grasp_no_detector": lambda: _drive(_grasp(), detector=False),
    "grasp_not_grasped": lambda: _drive(_grasp(jacobian=KIN, attempts=1), pinch_tolerance=0.0),
    "grasp_not_grasped_twice": lambda: _drive(_grasp(jacobian=KIN), pinch_tolerance=0.0),
    "grasp_min_aperture": lambda: _drive(_grasp(jacobian=KIN, min_held_aperture=0.02)),
    "grasp_dropped": lambda: _drive(_grasp(jacobian=KIN, hold_time=2.0),
                                    hook=_at_phase("hold", 5, _drop)),
    "grasp_contact_lost_servo": lambda: _drive(_grasp(jacobian=KIN), object_xy=(0.11, 0.07),
                                               hook=_at_phase("servo", 3, _lift_table)),
    "grasp_contact_fails": lambda: _drive(_grasp(), tip_length=0.0),
    "grasp_probe_fails": lambda: _drive(_grasp(), base_scale=0.0),
    "grasp_probe_contact_lost": lambda: _drive(_grasp(), hook=_at_phase("probe", 10, _lift_table)),
    "grasp_timeout": lambda: _drive(_grasp_timeout()),
    "grasp_probe_timeout": lambda: _drive(lambda: GraspSmallObject(
        safety=Safety(timeout=13.0), force=2.0, radius=3.0, hold_time=1.0)),
    "grasp_detector_raises": lambda: _drive(lambda: GraspSmallObject(_Broken(), force=2.0)),
    "grasp_cancel_close": lambda: _drive(_grasp(jacobian=KIN), hook=_at_phase("close", 2, _cancel)),
    "grasp_unpaced_close": lambda: _drive(_grasp(jacobian=KIN, max_force=6.0, close_speed=None),
                                          world=_PushingTips(grip_speed=0.2, lift_speed=0.01)),
    # TracePath
    "trace_closed_loop": lambda: _drive(_trace(), friction=1.0, base_scale=0.75, object_xy=None),
    "trace_open_stream": lambda: _drive(_trace(open_loop=True), friction=1.0, base_scale=0.75,
                                        object_xy=None),
    "trace_open_segments": lambda: _drive(_trace(open_loop=True, open_loop_mode="segments"),
                                          object_xy=None),
    "trace_probed": lambda: _drive(_trace(jacobian=None), friction=1.0, base_scale=0.75,
                                   object_xy=None),
    "trace_kinematic_peak": lambda: _drive(_trace(jacobian="kinematic", point="peak"),
                                           object_xy=None),
    "trace_cop_px": lambda: _drive(_trace(point="cop", units="px",
                                          waypoints=((0.0, 0.0), (15.0, 0.0), (15.0, 10.0))),
                                   object_xy=None),
    "trace_in_contact_already": lambda: _drive(_trace(), object_xy=None, before=_touch),
    "trace_contact_lost": lambda: _drive(_trace(), object_xy=None,
                                         hook=_at_phase("trace", 10, _lift_table)),
    "trace_contact_fails": lambda: _drive(_trace(), object_xy=None, tip_length=0.0),
    "trace_probe_fails": lambda: _drive(_trace(jacobian=None), object_xy=None, base_scale=0.0),
    "trace_off_view_absolute": lambda: _drive(
        _trace(units="px", relative=False, waypoints=((20.0, 20.0), (400.0, 20.0))),
        object_xy=None),
    "trace_off_view_relative": lambda: _drive(_trace(waypoints=((0.0, 0.0), (0.5, 0.0))),
                                              object_xy=None),
    "trace_timeout": lambda: _drive(
        lambda: TracePath(None, Safety(timeout=3.0), waypoints=square(0.04), units="m",
                          force=2.0, point="fingertips", jacobian=KIN), object_xy=None),
    "trace_timeout_tracing": lambda: _drive(
        lambda: TracePath(None, Safety(timeout=13.0), waypoints=square(0.04), units="m",
                          force=2.0, point="fingertips", jacobian=KIN), object_xy=None),
    "trace_probe_contact_lost": lambda: _drive(_trace(jacobian=None), object_xy=None,
                                               hook=_at_phase("probe", 30, _lift_table)),
    "trace_cancel": lambda: _drive(_trace(), object_xy=None, hook=_at_phase("trace", 5, _cancel)),
    # ProbeJacobian
    "probe_frictionless": lambda: _drive(_probe(), object_xy=None, before=_touch),
    "probe_sticky": lambda: _drive(_probe(), object_xy=None, friction=1.0, base_scale=0.75,
                                   before=_touch),
    "probe_keep_force_no_return": lambda: _drive(_probe(force=None, return_to_start=False),
                                                 object_xy=None, before=_touch),
    "probe_fails": lambda: _drive(_probe(), object_xy=None, base_scale=0.0, before=_touch),
    "probe_contact_lost": lambda: _drive(_probe(), object_xy=None, before=_touch,
                                         hook=_at_phase("probe", 20, _lift_table)),
    "probe_timeout": lambda: _drive(lambda: ProbeJacobian(None, Safety(timeout=1.0),
                                                          point="fingertips", force=2.0),
                                    object_xy=None, before=_touch),
    "probe_missing_joint": lambda: _drive(_probe(joints=("elbow", "arm")), object_xy=None,
                                          before=_touch),
    "probe_bad_point": lambda: _drive(_probe(point="middle"), object_xy=None),
    "probe_cancel": lambda: _drive(_probe(), object_xy=None, before=_touch,
                                   hook=_at_phase("probe", 15, _cancel)),
}


def _grasp_timeout() -> Callable[[], Skill[Any]]:
    return lambda: GraspSmallObject(safety=Safety(timeout=4.0), force=2.0, radius=3.0,
                                    jacobian=KIN, hold_time=5.0)


EXPECT = {
    "grasp_probed": "OK", "grasp_known_jacobian": "OK", "grasp_kinematic": "OK",
    "grasp_no_object": "NO_OBJECT", "grasp_no_detector": "BAD_INPUT",
    "grasp_not_grasped": "NOT_GRASPED", "grasp_not_grasped_twice": "NOT_GRASPED",
    "grasp_min_aperture": "NOT_GRASPED",
    "grasp_dropped": "DROPPED", "grasp_contact_lost_servo": "CONTACT_LOST",
    "grasp_contact_fails": "NO_CONTACT", "grasp_probe_fails": "JACOBIAN",
    "grasp_probe_contact_lost": "CONTACT_LOST", "grasp_timeout": "TIMEOUT",
    "grasp_probe_timeout": "TIMEOUT", "grasp_detector_raises": "INTERNAL_ERROR",
    "grasp_cancel_close": "CANCELLED", "grasp_unpaced_close": "EFFORT_LIMIT",
    "trace_closed_loop": "OK", "trace_open_stream": "OK", "trace_open_segments": "OK",
    "trace_probed": "OK", "trace_kinematic_peak": "OK", "trace_cop_px": "OK",
    "trace_in_contact_already": "OK", "trace_contact_lost": "CONTACT_LOST",
    "trace_contact_fails": "NO_CONTACT", "trace_probe_fails": "JACOBIAN",
    "trace_off_view_absolute": "BAD_INPUT", "trace_off_view_relative": "BAD_INPUT",
    "trace_timeout": "TIMEOUT", "trace_timeout_tracing": "TIMEOUT",
    "trace_probe_contact_lost": "CONTACT_LOST", "trace_cancel": "CANCELLED",
    "probe_frictionless": "OK", "probe_sticky": "OK", "probe_keep_force_no_return": "OK",
    "probe_fails": "JACOBIAN", "probe_contact_lost": "CONTACT_LOST", "probe_timeout": "TIMEOUT",
    "probe_missing_joint": "DRIVER_ERROR", "probe_bad_point": "BAD_INPUT",
    "probe_cancel": "CANCELLED",
}
"""The reason each scenario must end with (checked before the golden record)."""


# --- the sim with its oracle estimator -------------------------------------------------------

SIM_DIGITS = 6
"""Significant digits of the sim records' floats: MuJoCo's last bits may differ between builds."""
NEAR_TABLE: dict[str, Any] = {"gripper": "tendon", "sensor": False,
                              "robot": {"height": 0.012, "gripper": 0.04}}
"""The tendon gripper 1.2 cm above a plain table (a short approach keeps the runs short)."""


class _Logged(FaultyDriver):
    """A driver with every command it is sent logged, and its stops counted (no faults)."""

    def __init__(self, inner: RobotDriver) -> None:
        super().__init__(inner, [])
        self.commands: list[tuple[str, str, float]] = []

    def move_to(self, joint: Joint, value: float) -> None:
        self.commands.append(("move_to", joint, value))
        super().move_to(joint, value)

    def move_by(self, joint: Joint, delta: float) -> None:
        self.commands.append(("move_by", joint, delta))
        super().move_by(joint, delta)

    def set_velocity(self, joint: Joint, velocity: float) -> None:
        self.commands.append(("set_velocity", joint, velocity))
        super().set_velocity(joint, velocity)

    def stop(self) -> None:
        self.commands.append(("stop", "all", 0.0))
        super().stop()


def _sim_drive(make: Callable[[], Skill[Any]], scene: dict[str, Any],
               detector: str | None = None) -> dict[str, Any]:
    """Run a skill on the sim (seed 0, oracle estimator, fused sense) by ticking, and record
    what a caller can see, with the world's true force at the end."""
    pytest.importorskip("mujoco")
    from vpec_skills.registry import load_camera, load_detector, load_driver, load_estimator

    inner = load_driver("sim", scene=scene, seed=0)
    drv = _Logged(inner)
    with inner, load_camera("sim", driver=inner, view=0) as cam:
        est = load_estimator("oracle", driver=inner, camera=cam)
        det = load_detector("color", preset=detector) if detector else None
        ctx = SkillContext(drv, cam, est, det)
        sk = make()
        sk.start(ctx)
        phases, n = _tick_to_end(sk)
        rows = ctx.trace
        rec: dict[str, Any] = _norm({
            **_seen(sk, phases, n, rows, drv.commands, SIM_DIGITS),
            "row_digests": [_digest(row, SIM_DIGITS, 8) for row in rows],
            "stops": drv.stop_calls,
            "limits_after": inner.effort_limits(),
            "gt_force_after": inner.ground_truth().force,  # type: ignore[attr-defined]
        }, SIM_DIGITS)
    return rec


SIM_SCENARIOS: dict[str, Callable[[], dict[str, Any]]] = {
    "sim_make_contact_3n": lambda: _sim_drive(
        lambda: MakeContact(target_force=3.0, tolerance=0.3), NEAR_TABLE),
    "sim_trace_line": lambda: _sim_drive(
        lambda: TracePath(waypoints=((0.0, 0.0), (0.01, 0.0)), units="m", force=2.0,
                          speed=0.01, point="fingertips", jacobian="kinematic"),
        default_scene("trace-path", None)),
}
SIM_EXPECT = {"sim_make_contact_3n": "OK", "sim_trace_line": "OK"}
"""The reason each sim scenario must end with."""


# --- the gate ----------------------------------------------------------------------------------

PER_TICK = {"phases": "tick", "trace_phases": "row", "row_digests": "row"}
"""Per-tick fields (run-length encoded, except the row digests): a diff names the first tick
where they part."""


def _short(x: Any, n: int = 100) -> str:
    text = json.dumps(x, sort_keys=True)
    return text if len(text) <= n else text[: n - 3] + "..."


def _per_tick(key: str, v: list[Any]) -> list[Any]:
    return list(v) if key == "row_digests" else [x for x, k in v for _ in range(k)]


def diff_records(want: dict[str, Any], got: dict[str, Any]) -> list[str]:
    """One line per changed field of a scenario's record (per key for the dicts; the first
    differing tick for the per-tick fields), empty when nothing changed."""
    out: list[str] = []
    for key in sorted(set(want) | set(got)):
        if key not in got:
            out.append(f"{key}: no longer recorded")
            continue
        if key not in want:
            out.append(f"{key}: new field, {_short(got[key])}")
            continue
        a, b = want[key], got[key]
        if a == b:
            continue
        if key in PER_TICK:
            ea, eb = _per_tick(key, a), _per_tick(key, b)
            pairs = enumerate(zip(ea, eb, strict=False))
            i = next((i for i, (x, y) in pairs if x != y), min(len(ea), len(eb)))
            unit = PER_TICK[key]
            was = _short(ea[i]) if i < len(ea) else "(ended)"
            now = _short(eb[i]) if i < len(eb) else "(ended)"
            out.append(f"{key}: first differs at {unit} {i}: {was} -> {now} "
                       f"({len(ea)} -> {len(eb)} {unit}s)")
        elif isinstance(a, dict) and isinstance(b, dict):
            for sub in sorted(set(a) | set(b)):
                if sub not in b or sub not in a or a[sub] != b[sub]:
                    was = _short(a[sub]) if sub in a else "(absent)"
                    now = _short(b[sub]) if sub in b else "(absent)"
                    out.append(f"{key}.{sub}: {was} -> {now}")
        else:
            out.append(f"{key}: {_short(a)} -> {_short(b)}")
    return out


def _golden(sim: bool) -> dict[str, Any]:
    """The golden records (the fake world's, or the sim's); a missing file fails the test."""
    path = GOLDEN_SIM if sim else GOLDEN
    if not path.exists():
        pytest.fail(f"{path} is missing, so the pinned behaviour cannot be checked: restore it "
                    f"from git, or record it with {REGEN}{' --sim' if sim else ''}",
                    pytrace=False)
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def _check(name: str, got: dict[str, Any], reason: str, sim: bool) -> None:
    """Fail unless ``got`` ends with ``reason``, stopped the robot, and equals its golden
    record; the failure lists every changed field."""
    assert got["reason"] == reason, got["message"]
    assert got["stops"] >= 1, "the robot was not stopped on the way out"
    golden = _golden(sim)
    flag = f"{REGEN}{' --sim' if sim else ''} {name}"
    if name not in golden:
        pytest.fail(f"{name} has no golden record; record it with {flag}", pytrace=False)
    changes = diff_records(golden[name], got)
    if changes:
        pytest.fail(f"{name} changed from its golden record:\n  " + "\n  ".join(changes)
                    + f"\nif the change is intended, regenerate with {flag}", pytrace=False)


def test_probe_phases_name_its_measurements() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    _touch(ctx)
    sk = ProbeJacobian(point="fingertips", force=2.0)
    sk.start(ctx)
    seen = [sk.phase]
    while sk.status is Status.RUNNING:
        sk.tick()
        seen.append(sk.phase)
    assert [ph for ph, _n in _runs(seen)] == [*PROBE_PHASES, *PROBE_PHASES, "succeeded"]
    assert sk.result is not None and all(r["phase"] in PROBE_PHASES for r in sk.result.trace)


def test_every_scenario_has_an_expected_reason() -> None:
    assert set(EXPECT) == set(SCENARIOS)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_behaviour_is_pinned(name: str) -> None:
    _check(name, SCENARIOS[name](), EXPECT[name], sim=False)


def test_every_sim_scenario_has_an_expected_reason() -> None:
    assert set(SIM_EXPECT) == set(SIM_SCENARIOS)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SIM_SCENARIOS))
def test_sim_behaviour_is_pinned(name: str) -> None:
    _check(name, SIM_SCENARIOS[name](), SIM_EXPECT[name], sim=True)


def _altered(rec: dict[str, Any], tick: int) -> dict[str, Any]:
    """``rec`` with one metric and the phase at ``tick`` changed."""
    out: dict[str, Any] = json.loads(json.dumps(rec))
    key = sorted(out["metrics"])[0]
    out["metrics"][key] = "changed"
    phases = _per_tick("phases", out["phases"])
    phases[tick] = "elsewhere"
    out["phases"] = _runs(phases)
    return out


def test_a_changed_record_fails_with_a_diff_of_what_changed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    got = json.loads(GOLDEN.read_text())["grasp_no_object"]
    path = tmp_path / "golden.json"
    path.write_text(json.dumps({"grasp_no_object": _altered(got, 0)}))
    monkeypatch.setattr(sys.modules[__name__], "GOLDEN", path)
    with pytest.raises(pytest.fail.Exception) as failed:
        _check("grasp_no_object", got, "NO_OBJECT", sim=False)
    text = str(failed.value)
    metric = sorted(got["metrics"])[0]
    assert f'metrics.{metric}: "changed" -> ' in text
    assert 'phases: first differs at tick 0: "elsewhere" -> ' in text
    assert len(text.splitlines()) == 4, "a heading, the two changes and how to regenerate"
    assert f"{REGEN} grasp_no_object" in text
    path.write_text(json.dumps({"grasp_no_object": got}))
    _check("grasp_no_object", got, "NO_OBJECT", sim=False)


def test_a_missing_golden_file_or_record_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    got = json.loads(GOLDEN.read_text())["grasp_no_object"]
    module = sys.modules[__name__]
    monkeypatch.setattr(module, "GOLDEN", tmp_path / "absent.json")
    with pytest.raises(pytest.fail.Exception, match=r"absent\.json is missing"):
        _check("grasp_no_object", got, "NO_OBJECT", sim=False)
    monkeypatch.setattr(module, "GOLDEN_SIM", tmp_path / "absent_sim.json")
    with pytest.raises(pytest.fail.Exception, match=r"absent_sim\.json is missing"):
        _golden(sim=True)
    (tmp_path / "absent.json").write_text("{}")
    with pytest.raises(pytest.fail.Exception, match="grasp_no_object has no golden record"):
        _check("grasp_no_object", got, "NO_OBJECT", sim=False)


def test_regenerating_takes_the_flag_and_prints_the_diff(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "golden.json"
    monkeypatch.setattr(sys.modules[__name__], "GOLDEN", path)
    assert main(["grasp_no_object"]) == 2 and not path.exists()
    assert "--regen" in capsys.readouterr().err
    got = SCENARIOS["grasp_no_object"]()
    path.write_text(json.dumps({"grasp_no_object": _altered(got, 1)}))
    assert main(["--regen", "grasp_no_object"]) == 0
    out = capsys.readouterr().out
    assert "grasp_no_object: CHANGED" in out and "first differs at tick 1" in out
    assert json.loads(path.read_text()) == {"grasp_no_object": got}
    assert main(["--regen", "nosuch"]) == 2


def main(argv: list[str]) -> int:
    """``--regen [--sim] [NAME ...]``: rewrite golden records, printing what changed."""
    ap = argparse.ArgumentParser(
        prog="python tests/test_skills_pinned.py",
        description="Rewrite the pinned skill records from the code (only for an intended "
                    "behaviour change), printing the diff of every changed scenario.")
    ap.add_argument("--regen", action="store_true", help="required: rewrite the records")
    ap.add_argument("--sim", action="store_true",
                    help=f"the sim scenarios ({GOLDEN_SIM.name}) instead of the fake world's")
    ap.add_argument("names", nargs="*", help="scenarios to rewrite (default: all)")
    args = ap.parse_args(argv)
    if not args.regen:
        ap.print_usage(sys.stderr)
        print("nothing written: pass --regen to rewrite the golden records", file=sys.stderr)
        return 2
    scenarios, path = (SIM_SCENARIOS, GOLDEN_SIM) if args.sim else (SCENARIOS, GOLDEN)
    unknown = sorted(set(args.names) - set(scenarios))
    if unknown:
        print(f"unknown scenario(s): {', '.join(unknown)}", file=sys.stderr)
        return 2
    old: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
    new = dict(old)
    for name in args.names or list(scenarios):
        got = scenarios[name]()
        if name not in old:
            print(f"{name}: new ({got['reason']}, {got['ticks']} ticks)")
        else:
            changes = diff_records(old[name], got)
            print(f"{name}: {'CHANGED' if changes else 'unchanged'}")
            for line in changes:
                print(f"  {line}")
        new[name] = got
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(new, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    sys.exit(main(sys.argv[1:]))
