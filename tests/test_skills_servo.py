"""Tests of vpec_skills.skills.servo: the shared parameters and prefix of the servoing skills."""

from __future__ import annotations

import dataclasses

import pytest

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import GraspParams, TracePathParams
from vpec_skills.skills.servo import ServoParams


def test_the_servoing_skills_share_one_vocabulary() -> None:
    shared = {f.name: f.type for f in dataclasses.fields(ServoParams)}
    for params in (GraspParams, TracePathParams):
        own = {f.name: f.type for f in dataclasses.fields(params)}
        assert {k: own[k] for k in shared} == shared


@pytest.mark.parametrize(("kw", "match"), [
    ({"force": 0.0}, "force must be > 0"),
    ({"force": 7.8}, "force \\+ force_tolerance must stay below max_force"),
    ({"jacobian": "rigid"}, "jacobian must be a 2x2 matrix or 'kinematic'"),
])
def test_bad_shared_parameters_are_refused(kw: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        ServoParams(**kw)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match=match):
        GraspParams(**kw)  # type: ignore[arg-type]
