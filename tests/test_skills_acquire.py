"""Tests of vpec_skills.skills.acquire: press, then the given, kinematic or probed Jacobian."""

from __future__ import annotations

import numpy as np
import pytest
from vpec_fake import FakeWorld, make_context

from vpec_skills.control import ImageJacobian
from vpec_skills.skills import AcquireContact, MakeContact, Reason, Status

KIN = np.array([[1000.0, 0.0], [0.0, 1000.0]])


def test_a_given_jacobian_is_kept_after_the_press() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    given = ImageJacobian(KIN)
    sk = AcquireContact(force=2.0, jacobian=given)
    r = sk.run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert sk.jacobian is given and [c.skill for c in r.children] == ["make_contact"]
    assert sk.stiffness is not None and sk.stiffness > 0


def test_the_kinematic_jacobian_comes_from_the_homography_at_the_contact() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = AcquireContact(force=2.0, jacobian="kinematic")
    assert sk.run(ctx).succeeded
    assert sk.jacobian is not None and np.linalg.matrix_rank(sk.jacobian.J) == 2


def test_without_a_jacobian_it_probes_one() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = AcquireContact(force=2.0)
    r = sk.run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert [c.skill for c in r.children] == ["make_contact", "probe_jacobian"]
    assert sk.jacobian is not None
    assert np.allclose(np.diag(sk.jacobian.J), np.diag(KIN) * 0.8, rtol=0.5)


def test_reuse_contact_skips_the_press_when_already_pressing() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    assert MakeContact(target_force=2.0).run(ctx).succeeded
    sk = AcquireContact(force=2.0, jacobian="kinematic", reuse_contact=True)
    r = sk.run(ctx)
    assert r.status is Status.SUCCEEDED and r.children == []
    assert sk.stiffness is None and sk.jacobian is not None


def test_a_failed_press_fails_with_the_press_reason() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None, tip_length=0.0))
    r = AcquireContact(force=2.0).run(ctx)
    assert r.reason is Reason.NO_CONTACT


def test_an_unknown_point_is_refused() -> None:
    from vpec_skills.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="point"):
        AcquireContact(point="middle")


def test_a_known_jacobian_stands_in_where_the_camera_shows_no_contact_point(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import vpec_skills.skills.acquire as acquire
    from vpec_skills.errors import InvalidInputError

    def unseen(*_a: object, **_k: object) -> ImageJacobian:
        raise InvalidInputError("a kinematic Jacobian needs a calibrated camera and a contact")

    monkeypatch.setattr(acquire, "kinematic_at_contact", unseen)
    known = ImageJacobian(KIN)
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = AcquireContact(force=2.0, jacobian="kinematic", known=known)
    assert sk.run(ctx).succeeded and sk.jacobian is known
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    r = AcquireContact(force=2.0, jacobian="kinematic").run(ctx)
    assert r.reason is Reason.BAD_INPUT and "kinematic Jacobian" in r.message


def test_a_settled_press_waits_for_the_camera_to_show_its_point(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The fused sense can report a press before the camera sees it: the kinematic Jacobian
    is taken once the point shows, within ``point_wait``; past it the press is BAD_INPUT."""
    import vpec_skills.skills.acquire as acquire
    from vpec_skills.errors import InvalidInputError
    from vpec_skills.skills.points import kinematic_at_contact as real

    shown_after = {"frames": 5}

    def late(*a: object, **k: object) -> ImageJacobian:
        if shown_after["frames"] > 0:
            shown_after["frames"] -= 1
            raise InvalidInputError("a kinematic Jacobian needs a calibrated camera and a contact")
        return real(*a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(acquire, "kinematic_at_contact", late)
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = AcquireContact(force=2.0, jacobian="kinematic")
    r = sk.run(ctx)
    assert r.succeeded, r.message
    assert sk.jacobian is not None and shown_after["frames"] == 0
    durations = []
    for wait in (0.0, 0.5):
        shown_after["frames"] = 10_000
        _w, _d, ctx = make_context(FakeWorld(object_xy=None))
        r = AcquireContact(force=2.0, jacobian="kinematic", point_wait=wait).run(ctx)
        assert r.reason is Reason.BAD_INPUT
        durations.append(r.duration)
    assert 0.5 <= durations[1] - durations[0] < 0.6, "gave up once point_wait had passed"
    with pytest.raises(InvalidInputError, match="point_wait"):
        AcquireContact(point_wait=-1.0)
