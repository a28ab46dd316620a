"""What the skills that servo a contact in the image share: their parameters and their prefix.

:class:`ServoParams` names the parameters every such skill has, once, with their units;
:class:`ServoSkill` holds the force (:meth:`Skill.force_hold`), presses and takes the image
Jacobian (an :class:`~vpec_skills.skills.acquire.AcquireContact` child) and then servoes with
one :class:`~vpec_skills.control.IBVSServo` step. TracePath and GraspSmallObject are built on
it, and so can a new skill be.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from vpec_skills.control import ForceParams, IBVSServo, ImageJacobian
from vpec_skills.errors import InvalidInputError
from vpec_skills.skills.acquire import AcquireContact, AcquireParams
from vpec_skills.skills.compose import ChildStep
from vpec_skills.skills.context import Observation, joint_positions
from vpec_skills.skills.probe_jacobian import ProbeParams
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.skill import Skill
from vpec_skills.types import FloatArray


@dataclass(frozen=True)
class ServoParams:
    """The parameters every skill that presses and servoes has; each word means the same in
    every such skill.

    Attributes:
        force: force held on the surface (N).
        force_tolerance: how close to ``force`` the first press must settle (N).
        max_force: safety ceiling (N).
        force_params: how the lift regulates the force.
        jacobian: a known image Jacobian (2 x 2, px/m); "kinematic" = the rigid-robot one from
            the homography at the contact; None = probe it.
        gain: IBVS lambda (1/s).
        max_speed: largest joint speed while servoing (m/s).
        broyden_alpha: online Jacobian update rate (0 disables it).
        contact_lost_time: contact may vanish this long (s) before CONTACT_LOST.
        probe: probing parameters (its ``joints`` are the joints servoed).
        timeout: frame-time budget (s).
    """

    force: float = 2.0
    force_tolerance: float = 0.4
    max_force: float = 8.0
    force_params: ForceParams = field(default_factory=ForceParams)
    jacobian: tuple[tuple[float, float], tuple[float, float]] | str | None = None
    gain: float = 2.0
    max_speed: float = 0.03
    broyden_alpha: float = 0.1
    contact_lost_time: float = 0.5
    probe: ProbeParams = field(default_factory=ProbeParams)
    timeout: float = 120.0

    def __post_init__(self) -> None:
        if not self.force > 0:
            raise InvalidInputError(f"force must be > 0, got {self.force} N")
        if self.force + self.force_tolerance >= self.max_force:
            raise InvalidInputError("force + force_tolerance must stay below max_force")
        if isinstance(self.jacobian, str) and self.jacobian != "kinematic":
            raise InvalidInputError(f"jacobian must be a 2x2 matrix or 'kinematic', got "
                                    f"{self.jacobian!r}")


SP = TypeVar("SP", bound=ServoParams)


class ServoSkill(Skill[SP]):
    """Base of a skill that presses, takes the image Jacobian, then servoes while holding the
    force: call :meth:`begin_servo` from ``_begin``, :meth:`start_acquire` to press, and
    :meth:`acquired` every frame until it succeeds; then :attr:`servo` steps the joints. While
    the press and the probe run, the skill's phase follows theirs, so its ``Phase`` has members
    valued "contact" and "probe"."""

    jacobian: ImageJacobian | None = None
    """The image Jacobian: the given one from the start, the acquired one after the press."""
    servo: IBVSServo | None = None
    """The servo step, once the Jacobian is known."""

    def default_safety(self) -> Safety:
        """The ceiling at ``max_force`` and the budget ``timeout``."""
        return Safety(max_force=self.params.max_force, timeout=self.params.timeout)

    def begin_servo(self) -> None:
        """Set up the force hold and the given Jacobian (call from ``_begin``)."""
        p = self.params
        self.regulator = self.force_hold(p.force_params, p.force_tolerance)
        self.acquire: AcquireContact | None = None
        if p.jacobian is not None and not isinstance(p.jacobian, str):
            self.jacobian = ImageJacobian(np.asarray(p.jacobian, dtype=np.float64))

    def start_acquire(self, point: str, reuse_contact: bool = False,
                      press_only: bool = False) -> None:
        """Start the press and the Jacobian (the known one is kept, unless "kinematic", which
        is taken again at the new contact, or kept where the camera shows none; none with
        ``press_only``)."""
        p = self.params
        jacobian = "kinematic" if p.jacobian == "kinematic" else self.jacobian
        self.acquire = self.start_child(AcquireContact(AcquireParams(
            force=p.force, force_tolerance=p.force_tolerance, max_force=p.max_force,
            force_params=p.force_params, jacobian=jacobian, point=point, probe=p.probe,
            reuse_contact=reuse_contact, contact_timeout=min(30.0, p.timeout),
            press_only=press_only, known=self.jacobian), self.safety))

    def acquired(self, obs: Observation, deadband_px: float) -> ChildStep:
        """One frame of the press and the Jacobian; once they succeed, the force hold takes
        the stiffness measured and :attr:`servo` the Jacobian, with ``deadband_px`` (px)."""
        p = self.params
        assert self.acquire is not None
        step = self.acquire.run_for(self, obs)
        if step.succeeded:
            self.regulator.set_stiffness(self.acquire.stiffness)
            if self.acquire.jacobian is not None:
                self.jacobian = self.acquire.jacobian
                self.servo = IBVSServo(self.jacobian, p.gain, p.max_speed, deadband_px,
                                       p.broyden_alpha)
        return step

    def joints(self, obs: Observation) -> FloatArray:
        """The servoed joints' positions (m)."""
        return joint_positions(obs, self.params.probe.joints)

    def command_joints(self, q: Sequence[float] | FloatArray) -> None:
        """Move the servoed joints to ``q`` (m)."""
        for j, v in zip(self.params.probe.joints, q, strict=True):
            self.command(j, float(v))  # type: ignore[arg-type]
