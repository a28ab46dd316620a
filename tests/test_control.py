"""Tests of vpec_skills.control: bang-bang, the python-control PI design, the force hold, IBVS
and Broyden."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from vpec_skills.control import (
    FIT_LAGS,
    BangBangController,
    ForceParams,
    ForcePlant,
    ForceRegulator,
    IBVSController,
    IBVSServo,
    ImageJacobian,
    PIController,
    PIGains,
    check_force_loop,
    design_pi,
    fit_lagged_stiffness,
    frame_dt,
)
from vpec_skills.errors import InvalidInputError

DT = 1 / 30


def _simulate(ctrl: object, plant: ForcePlant, target: float, n: int = 150) -> np.ndarray:
    """Discrete lift with first-order lag and one frame of measurement delay."""
    depth_cmd = 0.0
    depth = 0.0
    a = math.exp(-DT / plant.tau)
    meas = [0.0] * (plant.delay_frames + 1)
    out = []
    for _ in range(n):
        f_meas = meas[0]
        depth_cmd -= ctrl.update(target, f_meas, DT)  # type: ignore[attr-defined]
        depth = a * depth + (1 - a) * depth_cmd
        f = plant.stiffness * depth
        meas = [*meas[1:], f]
        out.append(f)
    return np.array(out)


def test_bang_bang_directions_and_deadband() -> None:
    bb = BangBangController(deadband=0.2, fine_step=0.001, coarse_step=0.003, coarse_band=1.0)
    assert bb.update(3.0, 0.0, DT) == -0.003
    assert bb.update(3.0, 2.5, DT) == -0.001
    assert bb.update(3.0, 3.15, DT) == 0.0
    assert bb.update(3.0, 3.5, DT) == 0.001
    assert bb.update(3.0, 9.0, DT) == 0.003
    with pytest.raises(InvalidInputError):
        BangBangController(fine_step=0.0)


def test_bang_bang_settles_inside_deadband_on_a_compliant_plant() -> None:
    plant = ForcePlant(stiffness=400.0, tau=0.05, delay_frames=1)
    bb = BangBangController(deadband=0.25, fine_step=0.0005, coarse_step=0.002)
    f = _simulate(bb, plant, 3.0, n=200)
    assert np.all(np.abs(f[-30:] - 3.0) <= 0.3)


def test_pi_design_meets_margins_and_step_response() -> None:
    plant = ForcePlant(stiffness=400.0, tau=0.1, delay_frames=1)
    gains, chk = design_pi(plant, DT, phase_margin_deg=60.0, min_gain_margin_db=10.0)
    assert chk.stable
    assert chk.phase_margin_deg >= 60.0
    assert 20 * math.log10(chk.gain_margin) >= 10.0
    assert chk.overshoot_pct < 10.0
    assert chk.settling_time < 1.5
    assert chk.steady_state == pytest.approx(1.0, abs=1e-6)
    loop = ct.tf([gains.kp + gains.ki * DT, -gains.kp], [1, -1], DT) * plant.transfer_function(DT)
    _gm, pm, _wg, _wp = ct.margin(loop)
    assert pm == pytest.approx(chk.phase_margin_deg)


def test_designed_pi_regulates_the_simulated_plant_and_bad_gains_do_not() -> None:
    plant = ForcePlant(stiffness=400.0, tau=0.1, delay_frames=1)
    gains, _ = design_pi(plant, DT)
    f = _simulate(PIController(gains, max_step=0.01), plant, 3.0, n=90)
    assert abs(f[-1] - 3.0) < 0.02
    assert f.max() < 3.5
    hot = PIGains(kp=gains.kp * 20, ki=gains.ki * 20, dt=DT)
    assert not check_force_loop(plant, hot).stable


def test_pi_design_rejects_bad_plant() -> None:
    with pytest.raises(InvalidInputError):
        design_pi(ForcePlant(stiffness=-1.0), DT)


def test_jacobian_from_probes_and_ibvs_converges_with_a_wrong_jacobian() -> None:
    J_true = np.array([[1000.0, 80.0], [-50.0, 900.0]])
    probes = np.array([[0.01, 0.0], [0.0, 0.01]])
    J = ImageJacobian.from_probes(probes, probes @ J_true.T)
    assert np.allclose(J.J, J_true)
    wrong = ImageJacobian(J_true * np.array([[1.6, 1.0], [1.0, 0.6]]) + [[0, 200], [0, 0]])
    ctl = IBVSController(wrong, gain=3.0, max_speed=0.05, deadband_px=0.5)
    q = np.zeros(2)
    target = np.array([40.0, -25.0])
    for _ in range(150):
        m = J_true @ q
        q = q + ctl.update(target, m, DT)
    assert np.linalg.norm(target - J_true @ q) < 0.6


def test_broyden_moves_toward_the_true_jacobian_and_rejects_tiny_or_bad_moves() -> None:
    rng = np.random.default_rng(0)
    J_true = np.array([[1000.0, 0.0], [0.0, 900.0]])
    est = ImageJacobian(np.array([[700.0, 100.0], [0.0, 1200.0]]))
    e0 = np.linalg.norm(est.J - J_true)
    for _ in range(40):
        dq = rng.normal(0, 0.005, 2)
        est.broyden(dq, J_true @ dq, alpha=0.5)
    assert np.linalg.norm(est.J - J_true) < 0.2 * e0
    assert not est.broyden([1e-5, 0.0], [10.0, 0.0])
    assert not est.broyden([0.01, 0.0], [-1e4, 0.0], alpha=1.0)


def test_ibvs_deadband_and_speed_limit() -> None:
    ctl = IBVSController(ImageJacobian(np.eye(2) * 1000.0), gain=100.0, max_speed=0.01,
                         deadband_px=2.0)
    assert np.all(ctl.update([1.0, 1.0], [0.0, 0.0], DT) == 0)
    dq = ctl.update([500.0, 0.0], [0.0, 0.0], DT)
    assert np.max(np.abs(dq)) == pytest.approx(0.01 * DT)
    with pytest.raises(InvalidInputError):
        ImageJacobian(np.zeros((2, 2)))


def test_stiffness_margin_sizes_the_steps_for_a_stiffer_loop() -> None:
    def steps(margin: float) -> tuple[float, float]:
        fp = ForceParams(stiffness=1000.0, stiffness_margin=margin)
        ctl = ForceRegulator(lambda z: None, fp, tolerance=0.6).controller
        return ctl.fine_step, ctl.coarse_step  # type: ignore[attr-defined]

    fine1, coarse1 = steps(1.0)
    fine4, coarse4 = steps(4.0)
    assert fine4 == pytest.approx(fine1 / 4) and coarse4 == pytest.approx(coarse1 / 4)


def test_lagged_fit_needs_pairs_that_line_up() -> None:
    lifts = [0.300 - 0.0003 * i for i in range(12)]
    line = [((*reversed(lifts[max(0, i - FIT_LAGS):i + 1]),), 1000.0 * (0.300 - lifts[i]))
            for i in range(12)]
    assert fit_lagged_stiffness(line) == pytest.approx(1000.0)
    assert fit_lagged_stiffness(line, max_lag=1) == pytest.approx(1000.0)
    flat = [(z, 1.0 + (0.8 if i % 2 else 0.0)) for i, (z, _f) in enumerate(line)]
    assert fit_lagged_stiffness(flat) is None
    assert fit_lagged_stiffness(line[:3]) is None


@pytest.mark.parametrize("rate", [12.0, 30.0])
def test_the_force_hold_designs_its_pi_at_the_period_it_is_given(rate: float) -> None:
    fp = ForceParams(controller="pi", stiffness=1000.0)
    ctl = ForceRegulator(lambda z: None, fp, tolerance=0.3, period=1 / rate).controller
    assert isinstance(ctl, PIController) and ctl.gains.dt == pytest.approx(1 / rate)
    want, _ = design_pi(ForcePlant(stiffness=1000.0, tau=fp.lift_tau, delay_frames=1), 1 / rate)
    assert ctl.gains == want


def test_the_force_hold_refuses_a_period_that_is_not_positive() -> None:
    with pytest.raises(InvalidInputError, match="period"):
        ForceRegulator(lambda z: None, ForceParams(), tolerance=0.3, period=0.0)


def test_a_first_frame_counts_the_nominal_period() -> None:
    assert frame_dt(0.0, 1 / 12) == pytest.approx(1 / 12)
    assert frame_dt(0.05, 1 / 12) == 0.05


def test_the_servo_step_moves_toward_the_target_no_further_than_its_lead() -> None:
    J = ImageJacobian(np.diag([1000.0, 1000.0]))
    servo = IBVSServo(J, gain=2.0, max_speed=1.0, deadband_px=0.5, max_lead=0.01)
    q = np.zeros(2)
    ref = servo.step(q, (0.0, 0.0), (100.0, -5.0), q.copy(), DT)
    assert ref == pytest.approx([2.0 * 0.1 * DT, -2.0 * 0.005 * DT])
    far = servo.step(q, (0.0, 0.0), (1e6, 0.0), np.array([0.009, 0.0]), DT)
    assert far[0] == pytest.approx(0.01)
    ff = servo.step(q, (0.0, 0.0), (0.0, 0.0), q.copy(), DT, feedforward_px=(1.0, 0.0))
    assert ff == pytest.approx([0.001, 0.0])


def test_the_servo_step_refines_the_jacobian_once_the_joints_have_moved() -> None:
    J = ImageJacobian(np.diag([1000.0, 1000.0]))
    servo = IBVSServo(J, gain=2.0, max_speed=1.0, deadband_px=0.5, broyden_alpha=0.5)
    servo.step(np.zeros(2), (0.0, 0.0), (10.0, 0.0), np.zeros(2), DT)
    servo.step(np.array([0.001, 0.0]), (0.8, 0.0), (10.0, 0.0), np.zeros(2), DT)
    assert J.updates == 0  # 1 mm: too little motion to refine on
    servo.step(np.array([0.004, 0.0]), (3.2, 0.0), (10.0, 0.0), np.zeros(2), DT)
    assert J.updates == 1 and J.J[0, 0] == pytest.approx(900.0)
    servo.reset()
    servo.step(np.array([0.010, 0.0]), (9.0, 0.0), (10.0, 0.0), np.zeros(2), DT)
    assert J.updates == 1  # after a reset the next step only sets the reference point


def test_raising_the_hold_moves_its_reference_and_stays_within_its_lead() -> None:
    from types import SimpleNamespace

    sent: list[float] = []
    fp = ForceParams(max_lead=0.002)
    reg = ForceRegulator(sent.append, fp, tolerance=0.3)
    obs = SimpleNamespace(robot=SimpleNamespace(positions={"lift": 0.5}))
    reg.raise_by(obs, 2e-4)  # type: ignore[arg-type]
    assert reg.lift_ref == pytest.approx(0.5002) and sent[-1] == pytest.approx(0.5002)
    reg.raise_by(obs, 0.01)  # type: ignore[arg-type]
    assert reg.lift_ref == pytest.approx(0.502), "bounded like the hold's own steps"
    reg.raise_by(obs, -0.001)  # type: ignore[arg-type]
    assert reg.lift_ref == pytest.approx(0.501)
    with pytest.raises(InvalidInputError, match="lift"):
        reg.raise_by(SimpleNamespace(robot=SimpleNamespace(positions={})), 1e-4)  # type: ignore[arg-type]
