"""WipeSurface: touch, then stroke back and forth along one joint while holding the force."""

import enum
from dataclasses import dataclass

from vpec_skills.control import ForceParams
from vpec_skills.skills import (
    ContactWatch,
    MakeContact,
    Observation,
    Outcome,
    Reason,
    Safety,
    Skill,
    fail,
    handles,
    succeed,
)
from vpec_skills.types import Joint


@dataclass(frozen=True)
class WipeParams:
    """Hold ``force`` (N) for ``strokes`` strokes of ``stroke`` (m) along ``joint`` at ``speed``
    (m/s); contact may vanish for ``contact_lost_time`` (s); ``timeout`` (s) for it all."""

    force: float = 2.0
    stroke: float = 0.03
    strokes: int = 4
    speed: float = 0.01
    joint: Joint = "base"
    contact_lost_time: float = 0.5
    timeout: float = 60.0


class WipePhase(enum.StrEnum):
    TOUCH = "touch"
    STROKE = "stroke"


class WipeSurface(Skill[WipeParams]):
    """Touch with MakeContact, then wipe back and forth, holding the force all the way."""

    name = "wipe_surface"
    Params = WipeParams
    Phase = WipePhase

    def default_safety(self) -> Safety:
        return Safety(timeout=self.params.timeout)

    def _begin(self) -> None:
        self.hold = self.force_hold(ForceParams(), tolerance=0.3)
        self.watch = ContactWatch(self.params.contact_lost_time)
        self.touch = self.start_child(MakeContact(target_force=self.params.force))
        self.enter(WipePhase.TOUCH)

    @handles(WipePhase.TOUCH)
    def _touch(self, obs: Observation) -> Outcome | None:
        step = self.run_child(self.touch, obs)
        if step.succeeded:
            if self.touch.regulator is not None:
                self.hold.set_stiffness(self.touch.regulator.stiffness)
            self.home = self.goal = obs.robot.positions[self.params.joint]
            self.done = 0
            self.enter(WipePhase.STROKE)
        return step.outcome

    @handles(WipePhase.STROKE)
    def _stroke(self, obs: Observation) -> Outcome | None:
        p = self.params
        self.hold.step(obs, p.force)
        if self.watch.lost(obs.t, obs.state.contact):
            return fail(Reason.CONTACT_LOST, f"contact lost on stroke {self.done + 1}")
        end = self.home + (p.stroke if self.done % 2 == 0 else 0.0)
        step = p.speed * self.frame_dt(obs)
        self.goal = end if abs(end - self.goal) <= step else self.goal + step * (
            1 if end > self.goal else -1)
        self.command(p.joint, self.goal)
        if self.goal == end and abs(obs.robot.positions[p.joint] - end) < 1e-3:
            self.done += 1
        if self.done == p.strokes:
            return succeed(f"{p.strokes} strokes of {p.stroke} m at {p.force} N")
        return None
