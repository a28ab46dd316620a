"""The registry against a real (temporary) distribution with good and bad plugins."""

from __future__ import annotations

import importlib
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest
import stevedore

from vpec_skills import registry
from vpec_skills.errors import PluginInterfaceError, PluginLoadError, PluginNotFoundError
from vpec_skills.interfaces import Camera


@pytest.fixture()
def fake_dist(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """Install a distribution 'fakeplug' on sys.path, exactly as pip would lay it out."""
    (tmp_path / "fakeplug_mod.py").write_text(
        textwrap.dedent(
            '''
            import numpy as np
            from vpec_skills.interfaces import Camera
            from vpec_skills.types import Frame

            class GoodCamera(Camera):
                """A camera that returns black frames."""
                def __init__(self, width=8, height=6):
                    self.width, self.height, self.t = width, height, 0.0
                def read(self):
                    self.t += 1 / 30
                    return Frame(np.zeros((self.height, self.width, 3), np.uint8), self.t)

            class NotACamera:
                """Has no read()."""

            class Incomplete(Camera):
                """Forgets read()."""
            '''
        )
    )
    dist = tmp_path / "fakeplug-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakeplug\nVersion: 0.1\n")
    (dist / "RECORD").write_text("fakeplug_mod.py,,\nfakeplug-0.1.dist-info/METADATA,,\n")
    (dist / "entry_points.txt").write_text(
        "[vpec_skills.cameras]\n"
        "goodcam = fakeplug_mod:GoodCamera\n"
        "notacam = fakeplug_mod:NotACamera\n"
        "incomplete = fakeplug_mod:Incomplete\n"
        "broken = fakeplug_missing_module:Thing\n"
    )
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.syspath_prepend(str(tmp_path))
    # stevedore reads each namespace once per process (a plugin installed meanwhile is seen by
    # the next process); the test installs one into this process, so it starts a fresh read.
    monkeypatch.setattr(stevedore.ExtensionManager, "ENTRY_POINT_CACHE", {})
    importlib.invalidate_caches()
    yield tmp_path
    sys.modules.pop("fakeplug_mod", None)


def test_load_good_plugin_with_options(fake_dist: Path) -> None:
    cam = registry.load_camera("goodcam", width=4, height=3)
    assert isinstance(cam, Camera)
    with cam:
        assert cam.read().image.shape == (3, 4, 3)


def test_unknown_name_lists_available(fake_dist: Path) -> None:
    with pytest.raises(PluginNotFoundError) as err:
        registry.load_camera("goodcamm")
    assert "goodcamm" in str(err.value)
    assert "goodcam" in str(err.value) and "broken" in str(err.value)


def test_import_failure_carries_original_exception(fake_dist: Path) -> None:
    with pytest.raises(PluginLoadError, match="fakeplug_missing_module") as err:
        registry.load_camera("broken")
    assert isinstance(err.value.__cause__, ModuleNotFoundError)


def test_wrong_interface_refused(fake_dist: Path) -> None:
    with pytest.raises(PluginInterfaceError, match=r"does not implement vpec_skills\.Camera"):
        registry.load_camera("notacam")


def test_incomplete_plugin_refused(fake_dist: Path) -> None:
    with pytest.raises(PluginInterfaceError, match=r"abstract methods unimplemented: read"):
        registry.load_camera("incomplete")


def test_bad_options_named(fake_dist: Path) -> None:
    with pytest.raises(PluginLoadError, match="rejected its options"):
        registry.load_camera("goodcam", colour="red")


def test_listing_reports_broken_plugins_with_distribution(fake_dist: Path) -> None:
    infos = {i.name: i for i in registry.list_plugins(["vpec_skills.cameras"])}
    assert infos["goodcam"].distribution == "fakeplug"
    assert infos["goodcam"].description == "A camera that returns black frames."
    assert infos["goodcam"].error is None
    assert infos["broken"].error and "ModuleNotFoundError" in infos["broken"].error


def test_unknown_namespace() -> None:
    with pytest.raises(PluginNotFoundError, match="namespaces"):
        registry.load("vpec_skills.robots", "x")


def test_with_shared_hands_a_plugin_only_what_its_constructor_takes() -> None:
    from vpec_skills.registry import with_shared

    drv, cam = object(), object()
    assert with_shared("vpec_skills.estimators", "vpecnet", {"model": "tendon"},
                       driver=drv, camera=cam) == {"model": "tendon"}
    opts = with_shared("vpec_skills.estimators", "oracle", driver=drv, camera=cam)
    assert opts["driver"] is drv and opts["camera"] is cam
    assert with_shared("vpec_skills.estimators", "oracle", {"driver": 1}, driver=drv)["driver"] == 1
    assert with_shared("vpec_skills.estimators", "no-such-plugin", {"a": 1}, driver=drv) == {"a": 1}
