"""AcquireContact: press at a force, then take the image Jacobian given, the kinematic one, or
probe it. The prefix every skill that servoes a contact in the image runs before it moves.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from vpec_skills.control import ForceParams, ImageJacobian
from vpec_skills.errors import InvalidInputError
from vpec_skills.skills.compose import ChildStep
from vpec_skills.skills.context import Observation
from vpec_skills.skills.make_contact import MakeContact
from vpec_skills.skills.points import POINTS, kinematic_at_contact
from vpec_skills.skills.probe_jacobian import ProbeJacobian, ProbeParams
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.sequence import Sequence
from vpec_skills.skills.skill import Skill


@dataclass(frozen=True)
class AcquireParams:
    """Parameters of :class:`AcquireContact`.

    Attributes:
        force: force to press at (N).
        force_tolerance: how close to ``force`` the press must settle (N).
        max_force: safety ceiling (N).
        force_params: how the lift regulates force.
        jacobian: a known image Jacobian, "kinematic" (the rigid-robot one from the homography
            at the contact), or None (probe it).
        point: the servoed image point ("peak", "fingertips", "cop").
        probe: probing parameters (its ``point``, ``force`` and ``force_params`` are set from
            these).
        reuse_contact: skip the press when the latest frame already presses within
            ``force_tolerance`` of ``force`` (the Jacobian is then taken on the next frame).
        contact_timeout: frame-time budget of the press (s).
        press_only: press and take no Jacobian (a touch made to see the fingertips, say).
        known: the Jacobian an earlier press of the same skill took: kept where a "kinematic"
            one cannot be taken now (the camera shows no contact point on this press), since
            the rigid robot's Jacobian barely changes over the few centimetres between them.
        point_wait: how long (s of frame time) a settled press waits, the robot still, for the
            camera to show the contact point a "kinematic" Jacobian is taken at: the fused
            force sense can report a press from the finger's mechanics before the camera sees
            it. With no point by then (and none ``known``) the press fails with BAD_INPUT.
    """

    force: float = 2.0
    force_tolerance: float = 0.4
    max_force: float = 8.0
    force_params: ForceParams = field(default_factory=ForceParams)
    jacobian: ImageJacobian | str | None = None
    point: str = "fingertips"
    probe: ProbeParams = field(default_factory=ProbeParams)
    reuse_contact: bool = False
    contact_timeout: float = 30.0
    press_only: bool = False
    known: ImageJacobian | None = None
    point_wait: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.jacobian, str) and self.jacobian != "kinematic":
            raise InvalidInputError(f"jacobian must be an ImageJacobian, 'kinematic' or None, "
                                    f"got {self.jacobian!r}")
        if self.point not in POINTS:
            raise InvalidInputError(f"unknown point {self.point!r}; choose one of {POINTS}")
        if not self.point_wait >= 0.0:
            raise InvalidInputError(f"point_wait must be >= 0 s, got {self.point_wait}")


class AcquirePhase(enum.StrEnum):
    """What :class:`AcquireContact` is doing: pressing, then probing (where it probes)."""

    CONTACT = "contact"
    PROBE = "probe"


class AcquireContact(Sequence[AcquireParams]):
    """Press with MakeContact, then take the image Jacobian (see the module doc).

    After success :attr:`jacobian` holds the Jacobian and :attr:`stiffness` the contact
    stiffness (N/m) the press measured (None where it measured none).
    """

    name = "acquire_contact"
    Params = AcquireParams
    Phase = AcquirePhase

    def default_safety(self) -> Safety:
        """The ceiling at ``max_force``, the budget the press's and the probe's together."""
        p = self.params
        return Safety(max_force=p.max_force, timeout=p.contact_timeout + p.probe.timeout)

    def order(self) -> Iterator[Skill[Any] | None]:
        """A MakeContact (unless it reuses the press), then a ProbeJacobian where needed."""
        p = self.params
        self.jacobian = p.jacobian if isinstance(p.jacobian, ImageJacobian) else None
        self.stiffness: float | None = None
        self.enter(AcquirePhase.CONTACT)
        obs = self.obs
        pressing = (obs is not None and obs.state.contact
                    and abs(obs.state.force - p.force) <= p.force_tolerance)
        if p.reuse_contact and pressing:
            yield None
        else:
            touch = MakeContact(target_force=p.force, tolerance=p.force_tolerance,
                                max_force=p.max_force, settle_time=0.3, force_params=p.force_params,
                                timeout=p.contact_timeout)
            yield touch
            self.stiffness = touch.regulator.stiffness if touch.regulator is not None else None
        if p.press_only:
            return
        if p.jacobian == "kinematic":
            yield from self._kinematic()
        if self.jacobian is not None:
            return
        self.enter(AcquirePhase.PROBE)
        fp = p.force_params
        if self.stiffness is not None and fp.stiffness is None:
            fp = dataclasses.replace(fp, stiffness=self.stiffness)
        probe = ProbeJacobian(dataclasses.replace(p.probe, point=p.point, force=p.force,
                                                  force_params=fp))
        yield probe
        self.jacobian = probe.jacobian

    def _kinematic(self) -> Iterator[None]:
        """Take the kinematic Jacobian at the camera's contact point, waiting up to
        ``point_wait`` for the camera to show it; else the ``known`` one."""
        p = self.params
        assert self.obs is not None
        start = self.obs.t
        while True:
            try:
                self.jacobian = kinematic_at_contact(self.obs, p.point, p.probe.joints)
                return
            except InvalidInputError:
                if p.known is not None:
                    self.jacobian = p.known
                    return
                if self.obs.t - start >= p.point_wait:
                    raise
            yield None

    def run_for(self, parent: Skill[Any], obs: Observation) -> ChildStep:
        """One frame of this child for ``parent`` (:meth:`Skill.run_child`), whose phase
        follows this one's while it runs: contact, then probe."""
        step = parent.run_child(self, obs)
        if step.running and parent.phase != self.phase:
            parent.enter(self.phase)
        return step
