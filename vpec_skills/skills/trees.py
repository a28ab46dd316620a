"""Any skill as a py_trees behaviour (extra ``trees``: ``pip install vpec-skills[trees]``).

``update()`` ticks the skill once (one camera frame) and never blocks; ``terminate()`` cancels a
skill that is still running (pre-emption by a higher-priority branch, or tree shutdown), which
stops the robot. Arguments are passed in, not read from the blackboard; the result can be
written to a blackboard key for later behaviours.

Example::

    seq = py_trees.composites.Sequence("pick", memory=True, children=[
        SkillBehaviour("touch", lambda: MakeContact(target_force=2.0), ctx),
        SkillBehaviour("grasp", lambda: GraspSmallObject(det, force=2.0), ctx),
    ])
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:
    import py_trees
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError(
        "vpec_skills.skills.trees needs py_trees: pip install 'vpec-skills[trees]'"
    ) from exc

from vpec_skills.skills.context import SkillContext
from vpec_skills.skills.result import SkillResult, Status
from vpec_skills.skills.skill import Skill

_MAP = {
    Status.RUNNING: py_trees.common.Status.RUNNING,
    Status.SUCCEEDED: py_trees.common.Status.SUCCESS,
    Status.FAILED: py_trees.common.Status.FAILURE,
    Status.CANCELLED: py_trees.common.Status.FAILURE,
    Status.IDLE: py_trees.common.Status.INVALID,
}


class SkillBehaviour(py_trees.behaviour.Behaviour):  # type: ignore[misc]
    """Run a skill as a behaviour: a fresh skill from ``skill`` at each (re)start.

    Args:
        name: the behaviour's name in the tree.
        skill: a factory returning a new skill (preferred), or a skill instance to reuse.
        context: the :class:`SkillContext`, or a factory for it (called in ``initialise``).
        result_key: if given, the :class:`SkillResult` is written to this blackboard key.
    """

    def __init__(
        self,
        name: str,
        skill: Callable[[], Skill[Any]] | Skill[Any],
        context: SkillContext | Callable[[], SkillContext],
        result_key: str | None = None,
    ) -> None:
        super().__init__(name=name)
        self._factory = skill
        self._context = context
        self.skill: Skill[Any] | None = None
        self.result: SkillResult | None = None
        self.result_key = result_key
        self._bb: Any = None
        if result_key:
            self._bb = self.attach_blackboard_client(name=f"{name}-result")
            self._bb.register_key(key=result_key, access=py_trees.common.Access.WRITE)

    def initialise(self) -> None:
        """Make (or reuse) the skill and start it; the first frame is read on the first update."""
        self.skill = self._factory if isinstance(self._factory, Skill) else self._factory()
        ctx = self._context if isinstance(self._context, SkillContext) else self._context()
        self.result = None
        self.skill.start(ctx)
        self.feedback_message = self.skill.feedback

    def update(self) -> py_trees.common.Status:
        """Tick the skill once and map its status (CANCELLED and FAILED become FAILURE)."""
        if self.skill is None:
            return py_trees.common.Status.INVALID
        st = self.skill.tick()
        self.feedback_message = self.skill.feedback
        if st.done:
            self.result = self.skill.result
            if self.result is not None:
                self.feedback_message = f"{self.result.reason}: {self.result.message}"
                if self._bb is not None and self.result_key:
                    self._bb.set(self.result_key, self.result)
        return _MAP[st]

    def terminate(self, new_status: py_trees.common.Status) -> None:
        """Cancel a still-running skill (pre-emption or shutdown); harmless otherwise."""
        if self.skill is not None and self.skill.status is Status.RUNNING:
            self.skill.cancel()
            self.result = self.skill.result
