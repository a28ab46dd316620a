"""Find and load plugins by name through entry points.

Namespaces: ``vpec_skills.cameras``, ``vpec_skills.estimators``, ``vpec_skills.drivers``,
``vpec_skills.detectors``, ``vpec_skills.sensors``, ``vpec_skills.datasets``,
``vpec_skills.skills`` (skills for ``vpec run``) and ``vpec_skills.commands`` (CLI
subcommands). Everything goes through stevedore's managers: names from a
``NamedExtensionManager`` that loads none of them, loading from a ``DriverManager``, listing from
an ``ExtensionManager``. Unlike stevedore's default, a plugin that fails to import is an error
carrying the original exception, never a silent "not found". stevedore reads a namespace's
entry points once per process, so a plugin installed while a process runs is seen by the next.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from importlib.metadata import packages_distributions
from typing import TYPE_CHECKING, Any, TypeVar

import stevedore
from stevedore.exception import NoMatches

from vpec_skills.errors import (
    PluginError,
    PluginInterfaceError,
    PluginLoadError,
    PluginNotFoundError,
)
from vpec_skills.interfaces import (
    Camera,
    DatasetSource,
    ObjectDetector,
    PressureEstimator,
    PressureSensor,
    RobotDriver,
)

if TYPE_CHECKING:
    from vpec_skills.skills.skill import Skill

NAMESPACES: dict[str, type] = {
    "vpec_skills.cameras": Camera,
    "vpec_skills.estimators": PressureEstimator,
    "vpec_skills.drivers": RobotDriver,
    "vpec_skills.detectors": ObjectDetector,
    "vpec_skills.sensors": PressureSensor,
    "vpec_skills.datasets": DatasetSource,
}
SKILLS_NAMESPACE = "vpec_skills.skills"
"""Skills ``vpec run SKILL`` runs: each entry point names a :class:`~vpec_skills.skills.Skill`
subclass (loaded, not constructed, by :func:`load_skill_class`)."""
COMMANDS_NAMESPACE = "vpec_skills.commands"

T = TypeVar("T")


@dataclass(frozen=True)
class PluginInfo:
    """One registered plugin, as ``vpec plugins`` lists it."""

    namespace: str
    name: str
    target: str
    distribution: str
    description: str
    error: str | None = None


def _raise_load_failure(manager: Any, entrypoint: Any, exc: BaseException) -> None:
    raise PluginLoadError(
        f"plugin {entrypoint.name!r} ({entrypoint.value}) failed to load: "
        f"{type(exc).__name__}: {exc}"
    ) from exc


def _short(ns: str) -> str:
    return ns.rsplit(".", 1)[-1]


def _not_found(namespace: str, name: str) -> PluginNotFoundError:
    """The one "not found" error: what was asked for, and what there is."""
    names = available(namespace)
    listing = ", ".join(names) if names else "none installed"
    return PluginNotFoundError(
        f"no {_short(namespace)[:-1]} plugin named {name!r}; available: {listing}"
    )


def available(namespace: str) -> list[str]:
    """Names registered in ``namespace``, sorted, without importing them."""
    mgr: stevedore.NamedExtensionManager[Any] = stevedore.NamedExtensionManager(
        namespace, names=[], invoke_on_load=False)
    return sorted(set(mgr.entry_points_names()))


def require(namespace: str, name: str) -> None:
    """Raise :class:`PluginNotFoundError`, listing what is there, unless ``name`` is registered."""
    if name not in available(namespace):
        raise _not_found(namespace, name)


def load_plugin_class(namespace: str, name: str) -> Any:
    """Import and return the object registered as ``name`` in ``namespace``."""
    try:
        mgr: stevedore.DriverManager[Any] = stevedore.DriverManager(
            namespace,
            name,
            invoke_on_load=False,
            on_load_failure_callback=_raise_load_failure,
        )
    except NoMatches:
        raise _not_found(namespace, name) from None
    return mgr.driver


def load_skill_class(name: str, /) -> type[Skill[Any]]:
    """The :class:`~vpec_skills.skills.Skill` subclass registered as ``name`` in
    ``vpec_skills.skills``, e.g. ``load_skill_class("grasp")``."""
    from vpec_skills.skills.skill import Skill

    cls = load_plugin_class(SKILLS_NAMESPACE, name)
    if not (inspect.isclass(cls) and issubclass(cls, Skill)):
        raise PluginInterfaceError(
            f"plugin {name!r} in {SKILLS_NAMESPACE} is {cls!r}, not a subclass of "
            "vpec_skills.skills.Skill. Subclass vpec_skills.skills.Skill."
        )
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(getattr(cls, "__abstractmethods__", ())))
        raise PluginInterfaceError(
            f"plugin {name!r} in {SKILLS_NAMESPACE} ({cls.__name__}) leaves abstract methods "
            f"unimplemented: {missing}"
        )
    return cls


def with_shared(
    namespace: str, name: str, options: dict[str, Any] | None = None, **shared: Any
) -> dict[str, Any]:
    """``options`` plus each shared object (``driver=``, ``camera=``) that plugin ``name``'s
    constructor names as a parameter and ``options`` does not already set.

    The sim's camera and oracle need the driver, a network estimator needs neither: callers
    that build a rig hand every plugin what it can take.
    """
    opts = dict(options or {})
    try:
        params = inspect.signature(load_plugin_class(namespace, name)).parameters
    except (TypeError, ValueError, PluginError):
        return opts
    for key, value in shared.items():
        if key not in opts and value is not None and key in params:
            opts[key] = value
    return opts


def _check_interface(obj: Any, iface: type, namespace: str, name: str) -> None:
    if isinstance(obj, iface):
        return
    missing = [
        m
        for m in getattr(iface, "__abstractmethods__", ())
        if not callable(getattr(obj, m, None))
    ]
    detail = f"; missing: {', '.join(sorted(missing))}" if missing else ""
    raise PluginInterfaceError(
        f"plugin {name!r} in {namespace} is a {type(obj).__name__}, which does not implement "
        f"vpec_skills.{iface.__name__}{detail}. Subclass vpec_skills.{iface.__name__}."
    )


def load(namespace: str, name: str, /, **options: Any) -> Any:
    """Load plugin ``name`` of ``namespace``, construct it with ``options`` and check its type."""
    if namespace not in NAMESPACES:
        raise PluginNotFoundError(
            f"unknown namespace {namespace!r}; namespaces: {', '.join(NAMESPACES)}"
        )
    iface = NAMESPACES[namespace]
    factory = load_plugin_class(namespace, name)
    if inspect.isclass(factory):
        if not issubclass(factory, iface):
            _check_interface(factory, iface, namespace, name)
        if inspect.isabstract(factory):
            missing = ", ".join(sorted(getattr(factory, "__abstractmethods__", ())))
            raise PluginInterfaceError(
                f"plugin {name!r} in {namespace} ({factory.__name__}) leaves abstract methods "
                f"unimplemented: {missing}"
            )
    try:
        obj = factory(**options)
    except TypeError as exc:
        raise PluginLoadError(
            f"plugin {name!r} in {namespace} rejected its options: {exc}"
        ) from exc
    _check_interface(obj, iface, namespace, name)
    return obj


def load_camera(name: str, /, **options: Any) -> Camera:
    """Load the camera plugin ``name``, e.g. ``load_camera("sim", driver=drv, view=0)``."""
    cam: Camera = load("vpec_skills.cameras", name, **options)
    return cam


def load_estimator(name: str, /, **options: Any) -> PressureEstimator:
    """Load the pressure estimator plugin ``name``, e.g. ``load_estimator("vpecnet")``."""
    est: PressureEstimator = load("vpec_skills.estimators", name, **options)
    return est


def load_driver(name: str, /, **options: Any) -> RobotDriver:
    """Load the robot driver plugin ``name``, e.g. ``load_driver("sim", seed=0)``."""
    drv: RobotDriver = load("vpec_skills.drivers", name, **options)
    return drv


def load_detector(name: str, /, **options: Any) -> ObjectDetector:
    """Load the object detector plugin ``name``, e.g. ``load_detector("color", preset="penny")``."""
    det: ObjectDetector = load("vpec_skills.detectors", name, **options)
    return det


def load_sensor(name: str, /, **options: Any) -> PressureSensor:
    """Load the pressure sensor plugin ``name``."""
    sen: PressureSensor = load("vpec_skills.sensors", name, **options)
    return sen


def load_dataset(name: str, /, **options: Any) -> DatasetSource:
    """Load the data set source plugin ``name``, e.g. ``load_dataset("sim")``."""
    src: DatasetSource = load("vpec_skills.datasets", name, **options)
    return src


def _describe(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def _distribution(ep: Any) -> str:
    """The distribution that registered ``ep`` (stevedore's cached entry points carry none, so
    it is the one that installed the plugin's top-level package)."""
    dist = getattr(getattr(ep, "dist", None), "name", None)
    if dist:
        return str(dist)
    owners = packages_distributions().get(str(ep.value).split(":")[0].split(".")[0], ["?"])
    return owners[0]


def list_plugins(namespaces: list[str] | None = None) -> list[PluginInfo]:
    """Every registered plugin with its distribution and one-line description.

    A plugin that fails to import is listed with its error instead of being skipped.
    """
    out: list[PluginInfo] = []
    for ns in namespaces or [*NAMESPACES, SKILLS_NAMESPACE, COMMANDS_NAMESPACE]:
        failed: dict[str, str] = {}

        def note(_mgr: Any, ep: Any, exc: BaseException, failed: dict[str, str] = failed) -> None:
            failed[ep.name] = f"{type(exc).__name__}: {exc}"

        mgr: stevedore.ExtensionManager[Any] = stevedore.ExtensionManager(
            ns, invoke_on_load=False, on_load_failure_callback=note)
        loaded = {ext.name: ext.plugin for ext in mgr.extensions}
        for ep in sorted(mgr.list_entry_points(), key=lambda e: e.name):
            desc = _describe(loaded[ep.name]) if ep.name in loaded else ""
            out.append(PluginInfo(ns, ep.name, ep.value, _distribution(ep), desc,
                                  failed.get(ep.name)))
    return out
