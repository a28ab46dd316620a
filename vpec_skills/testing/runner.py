"""Run a contract on a registered plugin outside a test suite: the engine of
``vpec check-plugin``.

:func:`run_contract` runs one contract class of :mod:`vpec_skills.testing.contracts` under
pytest (in this process, quietly) with the fixtures given and returns one :class:`RuleResult`
per check, so the rules have one source: the classes an author subclasses in a test suite.
:func:`plugin_fixtures` builds those fixtures for a plugin named in the registry, with the
companions it needs (a driver for the sim's camera, a camera's frames for an estimator).
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import sys
import tempfile
import uuid
from collections.abc import Callable, Iterator, Mapping
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vpec_skills.errors import InvalidInputError, PluginError
from vpec_skills.interfaces import Camera, RobotDriver
from vpec_skills.registry import load, load_plugin_class, require, with_shared
from vpec_skills.skills.context import SkillContext
from vpec_skills.testing.contracts import (
    CameraContract,
    Contract,
    DetectorContract,
    DriverContract,
    EstimatorContract,
    SensorContract,
    SkillContract,
    rule_of,
)
from vpec_skills.types import Frame

SKILLS_NAMESPACE = "vpec_skills.skills"

CONTRACTS: dict[str, type[Contract]] = {
    "vpec_skills.drivers": DriverContract,
    "vpec_skills.cameras": CameraContract,
    "vpec_skills.estimators": EstimatorContract,
    "vpec_skills.detectors": DetectorContract,
    "vpec_skills.sensors": SensorContract,
    SKILLS_NAMESPACE: SkillContract,
}
"""The contract each plugin namespace's plugins are checked against."""

Fixture = Callable[[], AbstractContextManager[Any]]
"""Builds one fixture's value for one check: a context manager that yields it."""


@dataclasses.dataclass(frozen=True)
class RuleResult:
    """How one check of a contract went.

    Attributes:
        check: the check's name (its test function).
        rule: the rule it checks, in words.
        outcome: "PASS", "FAIL" or "SKIP".
        detail: why it failed or was skipped (empty on a pass).
    """

    check: str
    rule: str
    outcome: str
    detail: str = ""


def namespace_of(text: str) -> str:
    """The full namespace for ``text`` ("drivers", "driver" or "vpec_skills.drivers")."""
    full = text if text.startswith("vpec_skills.") else f"vpec_skills.{text}"
    if full in CONTRACTS:
        return full
    if f"{full}s" in CONTRACTS:
        return f"{full}s"
    names = ", ".join(n.rsplit(".", 1)[1] for n in CONTRACTS)
    raise InvalidInputError(f"no contract for namespace {text!r}; namespaces: {names}")


_PENDING: list[type[Contract]] = []


def _take() -> type[Contract]:
    """The contract class :func:`run_contract` is running (read by its generated module)."""
    return _PENDING.pop()


def _as_fixture(factory: Fixture) -> Any:
    def value(self: Contract) -> Iterator[Any]:
        with factory() as v:
            yield v

    return pytest.fixture(value)


_RANK = {"PASS": 0, "SKIP": 1, "FAIL": 2}


def _detail(report: pytest.TestReport, rule: str) -> str:
    if report.skipped and isinstance(report.longrepr, tuple):
        return str(report.longrepr[2]).removeprefix("Skipped: ")
    crash = getattr(report.longrepr, "reprcrash", None)
    text = str(crash.message) if crash is not None else report.longreprtext
    text = text.removeprefix("Failed: ").strip()
    flat = " ".join(text.split())
    return flat.removeprefix(rule).strip() if flat.startswith(rule) else flat


class _Collector:
    """A pytest plugin that keeps each check's outcome, with its rule."""

    def __init__(self) -> None:
        self.rules: dict[str, tuple[str, str]] = {}
        self.results: dict[str, RuleResult] = {}
        self.errors: list[str] = []

    def pytest_collection_modifyitems(self, items: list[pytest.Item]) -> None:
        for item in items:
            fn = getattr(item, "function", None)
            self.rules[item.nodeid] = (item.name, rule_of(fn) if fn else item.name)

    def pytest_collectreport(self, report: pytest.CollectReport) -> None:
        if report.failed:
            self.errors.append(report.longreprtext)

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        name, rule = self.rules.get(report.nodeid, (report.nodeid, report.nodeid))
        if report.passed and report.when != "call":
            return
        outcome = "PASS" if report.passed else "SKIP" if report.skipped else "FAIL"
        old = self.results.get(report.nodeid)
        if old is not None and _RANK[old.outcome] >= _RANK[outcome]:
            return
        detail = "" if outcome == "PASS" else _detail(report, rule)
        if outcome == "FAIL" and report.when != "call":
            detail = f"(in {report.when}) {detail}"
        self.results[report.nodeid] = RuleResult(name, rule, outcome, detail)


def run_contract(
    contract: type[Contract],
    fixtures: Mapping[str, Fixture],
    *,
    allow_motion: bool = False,
    real_robot: bool | None = None,
) -> list[RuleResult]:
    """Run ``contract``'s checks with ``fixtures`` and return their outcomes, in order.

    Args:
        contract: a class of :mod:`vpec_skills.testing.contracts`.
        fixtures: fixture name -> a factory of a context manager that yields its value, once
            per check.
        allow_motion: run the checks that move a real robot.
        real_robot: whether the plugin moves a real robot; None lets the contract decide.
    """
    attrs: dict[str, Any] = {k: _as_fixture(f) for k, f in fixtures.items()}
    attrs["allow_motion"] = allow_motion
    if real_robot is not None:
        attrs["real_robot"] = real_robot
    cls = type(f"Test{contract.__name__}", (contract,), attrs)
    collector = _Collector()
    module = f"test_vpec_check_{uuid.uuid4().hex[:12]}"
    with tempfile.TemporaryDirectory(prefix="vpec-check-") as tmp:
        path = Path(tmp) / f"{module}.py"
        source = f"from vpec_skills.testing.runner import _take\n\n{cls.__name__} = _take()\n"
        path.write_text(source, encoding="utf-8")
        ini = Path(tmp) / "pytest.ini"
        ini.write_text("[pytest]\n", encoding="utf-8")
        _PENDING[:] = [cls]
        try:
            code = pytest.main(
                [str(path), "-c", str(ini), "--rootdir", tmp, "--confcutdir", tmp,
                 "-p", "no:cacheprovider", "-p", "no:terminal", "-p", "no:randomly"],
                plugins=[collector],
            )
        finally:
            _PENDING.clear()
            sys.modules.pop(module, None)
    if collector.errors or code in (pytest.ExitCode.INTERNAL_ERROR, pytest.ExitCode.USAGE_ERROR):
        detail = " ".join(" ".join(collector.errors).split())[-400:]
        raise PluginError(f"the {contract.__name__} checks could not run (pytest exit {code}) "
                          f"{detail}".strip())
    return list(collector.results.values())


# ------------------------------------------------------------------------ plugin fixtures


@dataclasses.dataclass
class Companion:
    """A plugin that a checked plugin needs beside it: its name and options."""

    name: str
    options: dict[str, Any] = dataclasses.field(default_factory=dict)


class Rig:
    """The companions a check run shares (a driver, a camera, ...), built when first asked for
    and closed by :meth:`close`."""

    def __init__(self, driver: Companion | None = None, camera: Companion | None = None) -> None:
        self.specs = {"driver": driver, "camera": camera}
        self._stack = contextlib.ExitStack()
        self._built: dict[str, Any] = {}

    def driver(self) -> RobotDriver | None:
        """The companion driver (connected), or None without one."""
        drv: RobotDriver | None = self._get("driver", "vpec_skills.drivers")
        return drv

    def camera(self) -> Camera | None:
        """The companion camera (open), or None without one."""
        cam: Camera | None = self._get("camera", "vpec_skills.cameras")
        return cam

    def _get(self, what: str, namespace: str) -> Any:
        spec = self.specs[what]
        if spec is None:
            return None
        if what not in self._built:
            opts = dict(spec.options)
            if what == "camera":
                opts = with_shared(namespace, spec.name, opts, driver=self.driver())
            self._built[what] = self._stack.enter_context(load(namespace, spec.name, **opts))
        return self._built[what]

    def shared(self, namespace: str, name: str, options: Mapping[str, Any]) -> dict[str, Any]:
        """``options`` plus the companions plugin ``name``'s constructor takes."""
        params = inspect.signature(load_plugin_class(namespace, name)).parameters
        shared = {k: getter() for k, getter in (("driver", self.driver), ("camera", self.camera))
                  if k in params and k not in options}
        return with_shared(namespace, name, dict(options), **shared)

    def frames(self, n: int) -> list[Frame]:
        """``n`` new frames of the companion camera; a clear error without one."""
        cam = self.camera()
        if cam is None:
            raise InvalidInputError("these checks need frames: name a camera (--camera NAME)")
        return [cam.read() for _ in range(n)]

    def close(self) -> None:
        """Close every companion built."""
        self._built.clear()
        self._stack.close()


def empty_table(frame: Frame) -> Frame:
    """``frame`` painted over with its median colour: the same camera's view of an empty
    table."""
    colour = np.median(frame.image.reshape(-1, 3), axis=0).astype(np.uint8)
    return dataclasses.replace(frame, image=np.broadcast_to(colour, frame.image.shape).copy())


def _value(make: Callable[[], Any]) -> Fixture:
    return lambda: contextlib.nullcontext(make())


def plugin_fixtures(
    namespace: str, name: str, options: Mapping[str, Any], rig: Rig,
    skill_rig: Mapping[str, Companion] | None = None,
) -> dict[str, Fixture]:
    """The fixtures that ``namespace``'s contract needs, for plugin ``name`` built with
    ``options`` (and the companions of ``rig`` its constructor takes).

    Skills run on a new rig for each check, of ``skill_rig``'s driver, camera, estimator and
    detector (default: all ``fake``).
    """
    ns = namespace_of(namespace)
    if ns == SKILLS_NAMESPACE:
        return _skill_fixtures(name, dict(options), skill_rig or {})
    require(ns, name)

    def build() -> Any:
        return load(ns, name, **rig.shared(ns, name, options))

    if ns == "vpec_skills.drivers":
        return {"make_driver": _value(lambda: (lambda: load(ns, name, **options)))}
    plugin: Fixture = build
    out: dict[str, Fixture] = {_PLUGIN_FIXTURE[ns]: plugin}
    if ns == "vpec_skills.estimators":
        out["frames"] = _value(lambda: rig.frames(3))
    elif ns == "vpec_skills.detectors":
        out["object_frame"] = _value(lambda: rig.frames(1)[0] if rig.camera() else None)
        out["empty_frame"] = _value(lambda: empty_table(rig.frames(1)[0]) if rig.camera()
                                    else None)
    return out


def build_once(namespace: str, fixtures: Mapping[str, Fixture]) -> None:
    """Build the checked plugin once from ``fixtures`` (and close it), so that options it
    refuses are one clear error instead of a failure of every rule."""
    ns = namespace_of(namespace)
    key = {"vpec_skills.drivers": "make_driver", SKILLS_NAMESPACE: "make_skill"}.get(
        ns, _PLUGIN_FIXTURE.get(ns, ""))
    with fixtures[key]() as made:
        if key in ("make_driver", "make_skill"):
            made()


_PLUGIN_FIXTURE = {
    "vpec_skills.cameras": "camera",
    "vpec_skills.estimators": "estimator",
    "vpec_skills.detectors": "detector",
    "vpec_skills.sensors": "sensor",
}


def _skill_fixtures(
    name: str, options: dict[str, Any], parts: Mapping[str, Companion]
) -> dict[str, Fixture]:
    factory = load_plugin_class(SKILLS_NAMESPACE, name)
    specs = {k: parts.get(k) or Companion("fake") for k in
             ("driver", "camera", "estimator", "detector")}

    def make_skill(**kwargs: Any) -> Any:
        return factory(**{**options, **kwargs})

    @contextlib.contextmanager
    def context() -> Iterator[SkillContext]:
        with contextlib.ExitStack() as stack:
            made: dict[str, Any] = {}
            for part, ns in (("driver", "vpec_skills.drivers"), ("camera", "vpec_skills.cameras"),
                             ("estimator", "vpec_skills.estimators"),
                             ("detector", "vpec_skills.detectors")):
                spec = specs[part]
                opts = with_shared(ns, spec.name, spec.options, driver=made.get("driver"),
                                   camera=made.get("camera"))
                made[part] = stack.enter_context(load(ns, spec.name, **opts))
            yield SkillContext(made["driver"], made["camera"], made["estimator"],
                               made["detector"])

    return {"make_skill": _value(lambda: make_skill), "skill_context": context}


__all__ = [
    "CONTRACTS",
    "Companion",
    "Rig",
    "RuleResult",
    "build_once",
    "empty_table",
    "namespace_of",
    "plugin_fixtures",
    "run_contract",
]
