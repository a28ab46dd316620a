"""Bad input gets one clear message naming the problem: typed errors in the API, one line on
stderr and a non-zero exit code (no traceback) at the command line."""

from __future__ import annotations

import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from vpec_skills.cli.main import main, one_line
from vpec_skills.errors import (
    CalibrationError,
    CheckpointError,
    InvalidInputError,
    PluginNotFoundError,
    VpecError,
)
from vpec_skills.registry import available, load_camera, load_driver, load_estimator
from vpec_skills.types import Frame, PressureImage

HAVE_SIM = "sim" in available("vpec_skills.drivers")
HAVE_NET = "vpecnet" in available("vpec_skills.estimators")
needs_sim = pytest.mark.skipif(not HAVE_SIM, reason="needs the sim plugin")
needs_net = pytest.mark.skipif(not HAVE_NET, reason="needs the vpecnet plugin")


def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Run ``vpec`` in-process; return the exit code and stderr."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


def one_error_line(err: str) -> str:
    """The single error line of ``vpec`` stderr (argparse's usage lines aside)."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("vpec") and "error" in ln]
    assert len(lines) == 1, err
    return lines[0]


# --- images and frames ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("image", "words"),
    [
        (np.zeros((8, 8, 3), np.float32), "dtype float32"),
        (np.zeros((8, 8, 3), np.uint16), "dtype uint16"),
        (np.zeros((8, 8), np.uint8), "shape (H, W, 3)"),
        (np.zeros((8, 8, 4), np.uint8), "(8, 8, 4)"),
        (np.zeros((8, 8, 1), np.uint8), "(8, 8, 1)"),
        (np.zeros((0, 0, 3), np.uint8), "empty"),
        ([[1, 2, 3]], "numpy array"),
    ],
)
def test_bad_images_name_the_problem(image: object, words: str) -> None:
    with pytest.raises(InvalidInputError) as ei:
        Frame(image, 0.0)  # type: ignore[arg-type]
    assert words in str(ei.value)


@pytest.mark.parametrize(
    ("H", "words"),
    [
        (np.zeros((3, 3)), "cannot be inverted"),
        (np.array([[1.0, 0, 0], [2.0, 0, 0], [0, 0, 1]]), "cannot be inverted"),
        (np.full((3, 3), np.nan), "NaN"),
        (np.eye(2), "3"),
    ],
)
def test_bad_homographies_name_the_problem(H: np.ndarray, words: str) -> None:
    with pytest.raises(InvalidInputError) as ei:
        Frame(np.zeros((8, 8, 3), np.uint8), 0.0, homography=H)
    assert words in str(ei.value)


def test_bad_timestamp_and_empty_pressure() -> None:
    with pytest.raises(InvalidInputError, match="timestamp"):
        Frame(np.zeros((8, 8, 3), np.uint8), float("nan"))
    with pytest.raises(InvalidInputError, match="non-empty"):
        PressureImage(np.zeros((0, 0)), np.eye(3), np.zeros((0, 0)), 0.0)


def test_a_mis_shaped_estimate_is_a_dropped_frame_with_a_reason() -> None:
    from vpec_fake import AREA, HOMOGRAPHY, make_context

    _w, _d, ctx = make_context()

    class Small:
        gripper = "tendon"

        def estimate(self, frame: Frame) -> PressureImage:
            return PressureImage(np.zeros((4, 4)), HOMOGRAPHY, AREA[:4, :4], frame.timestamp)

    ctx.estimator = Small()  # type: ignore[assignment]
    obs = ctx.step()
    assert obs.pressure is None and ctx.estimator_errors == 1
    assert "shape (4, 4) differs" in (ctx.last_estimator_error or "")


def test_an_uninvertible_calibration_is_rejected(tmp_path: Path) -> None:
    from vpec_skills.calibration import load_calibration

    bad = {"K": np.eye(3).tolist(), "dist": [0.0] * 5, "homography": np.zeros((3, 3)).tolist(),
           "width": 64, "height": 48}
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(bad))
    with pytest.raises((CalibrationError, InvalidInputError)) as ei:
        load_calibration(p)
    assert "homography" in str(ei.value) or "inverted" in str(ei.value)
    with pytest.raises(CalibrationError, match="does not exist"):
        load_calibration(tmp_path / "none.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(CalibrationError, match="cannot read calibration"):
        load_calibration(tmp_path / "junk.json")


# --- checkpoints ---------------------------------------------------------------------------


@pytest.fixture()
def checkpoints(tmp_path: Path) -> dict[str, Path]:
    import torch

    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint at all")
    garbled = tmp_path / "garbled.pt"
    garbled.write_bytes(b"this is not a checkpoint")
    other = tmp_path / "other.pt"
    torch.save({"state_dict": {"w": torch.zeros(3)}}, other)
    return {"missing": tmp_path / "missing.pt", "corrupt": corrupt, "garbled": garbled,
            "mismatched": other}


@needs_net
@pytest.mark.parametrize(("which", "words"), [
    ("missing", "does not exist"), ("corrupt", "corrupt"), ("mismatched", "match"),
    ("garbled", "corrupt"),
])
def test_bad_checkpoints_raise_checkpoint_errors(
    checkpoints: dict[str, Path], which: str, words: str
) -> None:
    with pytest.raises(CheckpointError) as ei:
        load_estimator("vpecnet", model=str(checkpoints[which]))
    msg = str(ei.value)
    assert words in msg and str(checkpoints[which]) in msg


class _Touch:
    """Pickled, it runs ``touch marker`` when loaded with plain ``torch.load``/``pickle.load``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, ...]:
        return (os.system, (f"touch {self.marker}",))


@needs_net
def test_a_checkpoint_that_would_run_code_is_refused(tmp_path: Path) -> None:
    """Checkpoints load with ``weights_only=True``: a code-running pickle is refused unrun."""
    import torch

    marker = tmp_path / "ran"
    evil = tmp_path / "evil.pt"
    torch.save({"format": "vpecnet", "state_dict": _Touch(marker)}, evil)
    with pytest.raises(CheckpointError, match=r"evil\.pt"):
        load_estimator("vpecnet", model=str(evil))
    assert not marker.exists()


@needs_net
@pytest.mark.parametrize(
    "which", ["missing", "corrupt", "mismatched", "garbled"]
)
def test_vpec_estimate_with_a_bad_checkpoint_prints_one_line(
    checkpoints: dict[str, Path], which: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    import cv2

    img = tmp_path / "img.png"
    cv2.imwrite(str(img), np.zeros((48, 64, 3), np.uint8))
    code, err = cli(["estimate", str(img), "--model", str(checkpoints[which])], capsys)
    line = one_error_line(err)
    assert code == 1 and str(checkpoints[which]) in line and len(line) <= 480


@needs_net
def test_unknown_variant_is_named() -> None:
    with pytest.raises(InvalidInputError, match="unknown variant 'huge'"):
        load_estimator("vpecnet", variant="huge")


# --- plugins -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("loader", "name", "kind"),
    [(load_driver, "stretc", "driver"), (load_estimator, "oracl", "estimator"),
     (load_camera, "webcm", "camera")],
)
def test_unknown_plugin_names_list_the_known_ones(loader: object, name: str, kind: str) -> None:
    with pytest.raises(PluginNotFoundError) as ei:
        loader(name)  # type: ignore[operator]
    msg = str(ei.value)
    assert f"no {kind} plugin named {name!r}" in msg and "available:" in msg


@needs_sim
def test_cli_unknown_estimator_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(["run", "make-contact", "--estimator", "oracl", "--json"], capsys)
    assert code == 1 and "'oracl'" in one_error_line(err)


@needs_sim
def test_cli_unknown_driver_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(["run", "make-contact", "--driver", "stretc"], capsys)
    assert code == 1 and "'stretc'" in one_error_line(err)


def test_cli_faults_unknown_plugin_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(
        ["faults", "--estimator", "oracl", "--skills", "make_contact", "--faults", "none",
         "--seeds", "1"],
        capsys,
    )
    assert code == 1 and "'oracl'" in one_error_line(err)


# --- scene files ---------------------------------------------------------------------------


@needs_sim
@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("gripper: [tendon\n", "not valid YAML"),
        ("gripperr: tendon\n", "unknown key(s) 'gripperr'"),
        ("objects: [{kind: unicorn}]\n", "unknown object kind 'unicorn'"),
        ("gripper: claw\n", "unknown gripper 'claw'"),
        ("control_rate: -3\n", "control_rate"),
        ("faults: [{kind: gremlin, start: 1}]\n", "unknown fault kind 'gremlin'"),
        ("faults: [{kind: nan}]\n", "'kind' and 'start'"),
        ("- just\n- a list\n", "expected a mapping"),
    ],
)
def test_scene_file_errors_name_the_key(tmp_path: Path, text: str, words: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(InvalidInputError) as ei:
        load_driver("sim", scene=str(p))
    assert words in str(ei.value)


@needs_sim
def test_cli_scene_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("gripper: [tendon\n")
    code, err = cli(["run", "make-contact", "--scene", str(p)], capsys)
    assert code == 1 and "not valid YAML" in one_error_line(err)
    code, err = cli(["run", "make-contact", "--scene", str(tmp_path / "none.yaml")], capsys)
    assert code == 1 and "does not exist" in one_error_line(err)


@needs_sim
def test_scene_faults_reach_the_wrappers() -> None:
    from vpec_skills.faults import driver_faults

    drv = load_driver("sim", scene={"faults": [{"kind": "bias", "start": 1.0, "factor": 0.5}]})
    (f,) = driver_faults(drv)
    assert f.kind == "bias" and f.params == {"factor": 0.5}


# --- targets -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"target_force": -1.0}, "target_force must be positive"),
        ({"target_force": 0.0}, "target_force must be positive"),
        ({"target_force": 20.0, "max_force": 8.0}, "must stay below max_force"),
        ({"tolerance": 0.0}, "tolerance must be positive"),
        ({"target_force": float("nan")}, "target_force"),
        ({"speed": 1.0}, "no parameter"),
    ],
)
def test_make_contact_rejects_out_of_range_targets(kwargs: dict[str, float], words: str) -> None:
    from vpec_skills.skills import MakeContact

    with pytest.raises(InvalidInputError) as ei:
        MakeContact(**kwargs)  # type: ignore[arg-type]
    assert words in str(ei.value)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"waypoints": [(0.0, 0.0)]}, "at least two"),
        ({"waypoints": [(0.0, 0.0), (float("nan"), 0.0)]}, "NaN"),
        ({"waypoints": [(0, 0), (0.01, 0)], "force": 9.0}, "below max_force"),
        ({"waypoints": [(0, 0), (0.01, 0)], "units": "inch"}, "units"),
    ],
)
def test_trace_path_rejects_bad_paths(kwargs: dict[str, object], words: str) -> None:
    from vpec_skills.skills import TracePath

    with pytest.raises(InvalidInputError) as ei:
        TracePath(**kwargs)  # type: ignore[arg-type]
    assert words in str(ei.value)


def test_grasp_rejects_a_force_above_the_ceiling() -> None:
    from vpec_skills.skills import GraspSmallObject

    with pytest.raises(InvalidInputError, match="below max_force"):
        GraspSmallObject(None, force=10.0)
    with pytest.raises(InvalidInputError, match="must be > 0"):
        GraspSmallObject(None, force=-1.0)


def test_trace_path_rejects_a_waypoint_off_the_surface() -> None:
    from vpec_fake import make_context

    from vpec_skills.skills import TracePath

    _w, _d, ctx = make_context()
    r = TracePath(
        waypoints=[(0.0, 0.0), (5.0, 5.0)], units="m", force=2.0,
        jacobian=((1000.0, 0.0), (0.0, 1000.0)), timeout=5.0,
    ).run(ctx)
    assert r.reason == "BAD_INPUT" and "waypoint" in r.message


@needs_sim
@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["run", "make-contact", "--force", "-1"], "target_force must be positive"),
        (["run", "make-contact", "--force", "20"], "max_force"),
        (["run", "trace-path", "--waypoints", "5,5,6"], "--waypoints"),
    ],
)
def test_cli_out_of_range_targets(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = cli(argv, capsys)
    assert code == 1 and words in one_error_line(err)


# --- command-line arguments ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "code", "words"),
    [
        (["faults", "--seeds", "0"], 2, "--seeds: must be at least 1"),
        (["faults", "--seeds", "many"], 2, "expected a whole number"),
        (["faults", "--faults", "gremlin"], 1, "unknown fault 'gremlin'"),
        (["faults", "--skills", "juggle"], 1, "unknown skill 'juggle'"),
        (["faults", "--bogus"], 2, "unrecognized arguments: --bogus"),
        (["run", "juggle"], 1, "no skill plugin named 'juggle'; available: grasp"),
        (["run", "make-contact", "--seed", "x"], 2, "invalid int value: 'x'"),
        (["nonsense"], 2, "invalid choice: 'nonsense'"),
    ],
)
def test_bad_cli_arguments(
    argv: list[str], code: int, words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    got, err = cli(argv, capsys)
    assert got == code and words in one_error_line(err)


def test_one_line_folds_and_cuts() -> None:
    assert one_line(VpecError("a\n  b\n\nc")) == "a b c"
    assert len(one_line(VpecError("x" * 1000))) == 400
    assert one_line(VpecError("")) == "VpecError"


def test_unexpected_exceptions_are_one_line_without_traceback(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from vpec_skills.cli import faults_cmd

    def boom(self: object, args: object) -> int:
        raise RuntimeError("plugin exploded\nwith details")

    monkeypatch.setattr(faults_cmd.FaultsCommand, "run", boom)
    monkeypatch.delenv("VPEC_DEBUG", raising=False)
    code, err = cli(["faults"], capsys)
    line = one_error_line(err)
    assert code == 1 and "RuntimeError: plugin exploded with details" in line
    assert "VPEC_DEBUG" in line
