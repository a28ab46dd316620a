"""Find and load plugins by name through entry points.

Namespaces: ``vpec_skills.cameras``, ``vpec_skills.estimators``, ``vpec_skills.drivers``,
``vpec_skills.detectors``, ``vpec_skills.sensors``, ``vpec_skills.datasets`` (and
``vpec_skills.commands`` for CLI subcommands). Listing uses :mod:`importlib.metadata`, loading
stevedore's ``DriverManager``. Unlike stevedore's default, a plugin that fails to import is an
error carrying the original exception, never a silent "not found".
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, TypeVar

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

NAMESPACES: dict[str, type] = {
    "vpec_skills.cameras": Camera,
    "vpec_skills.estimators": PressureEstimator,
    "vpec_skills.drivers": RobotDriver,
    "vpec_skills.detectors": ObjectDetector,
    "vpec_skills.sensors": PressureSensor,
    "vpec_skills.datasets": DatasetSource,
}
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


def available(namespace: str) -> list[str]:
    """Names registered in ``namespace``, sorted, without importing them."""
    return sorted({ep.name for ep in entry_points(group=namespace)})


def require(namespace: str, name: str) -> None:
    """Raise :class:`PluginNotFoundError`, listing what is there, unless ``name`` is registered."""
    names = available(namespace)
    if name not in names:
        listing = ", ".join(names) if names else "none installed"
        raise PluginNotFoundError(
            f"no {_short(namespace)[:-1]} plugin named {name!r}; available: {listing}"
        )


def load_plugin_class(namespace: str, name: str) -> Any:
    """Import and return the object registered as ``name`` in ``namespace``.

    stevedore keeps a per-process entry-point cache that would hide plugins installed after the
    first lookup; it is dropped for this namespace so every load sees what is installed now.
    """
    stevedore.ExtensionManager.ENTRY_POINT_CACHE.pop(namespace, None)
    try:
        mgr = stevedore.DriverManager(
            namespace,
            name,
            invoke_on_load=False,
            on_load_failure_callback=_raise_load_failure,
        )
    except NoMatches:
        names = available(namespace)
        listing = ", ".join(names) if names else "none installed"
        raise PluginNotFoundError(
            f"no {_short(namespace)[:-1]} plugin named {name!r}; available: {listing}"
        ) from None
    except PluginLoadError:
        raise
    return mgr.driver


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


def list_plugins(namespaces: list[str] | None = None) -> list[PluginInfo]:
    """Every registered plugin with its distribution and one-line description.

    A plugin that fails to import is listed with its error instead of being skipped.
    """
    out: list[PluginInfo] = []
    for ns in namespaces or [*NAMESPACES, COMMANDS_NAMESPACE]:
        for ep in sorted(entry_points(group=ns), key=lambda e: e.name):
            dist = getattr(ep.dist, "name", None) or "?"
            try:
                obj = ep.load()
                desc, err = _describe(obj), None
            except Exception as exc:
                desc, err = "", f"{type(exc).__name__}: {exc}"
            out.append(PluginInfo(ns, ep.name, ep.value, dist, desc, err))
    return out
