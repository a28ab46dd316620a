"""``vpec calibrate`` on a synthesised board image with known intrinsics and homography."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from vpec_skills.calibration import REFERENCE_BOARD, load_calibration
from vpec_skills.cli.base import parse_options
from vpec_skills.cli.main import main
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import apply_homography

W, H = 640, 480
K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])


def _board_image(path: Path) -> np.ndarray:
    """Write a board image seen from 0.35 m, tilted 15 deg; return the true homography."""
    tex, S = REFERENCE_BOARD.render(px_per_square=120, margin_px=60)
    a = math.radians(15)
    R = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    t = np.array([-0.083, -0.05, 0.35])
    Hc = K @ np.column_stack([R[:, 0], R[:, 1], t])
    Hc /= Hc[2, 2]
    img = cv2.warpPerspective(tex, Hc @ np.linalg.inv(S), (W, H), borderValue=140)
    cv2.imwrite(str(path), img)
    return np.asarray(Hc, np.float64)


def test_calibrate_image_with_intrinsics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    Ht = _board_image(tmp_path / "board.png")
    out = tmp_path / "cal.json"
    rc = main(["calibrate", str(tmp_path / "board.png"), "--fx", "600", "--fy", "600", "--cx",
               "319.5", "--cy", "239.5", "-o", str(out), "--overlay", str(tmp_path / "o.png"),
               "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["corners"] == 8 and doc["intrinsics_source"] == "given"
    assert doc["reprojection_error_px"] <= 1.0
    assert not doc["warnings"]
    cal = load_calibration(out)
    pts = REFERENCE_BOARD.outline_m()
    err = np.linalg.norm(apply_homography(cal.homography, pts) - apply_homography(Ht, pts), axis=1)
    assert err.max() <= 2.0
    assert (tmp_path / "o.png").is_file()


def test_calibrate_guess_warns_and_offsets_surface(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    Ht = _board_image(tmp_path / "board.png")
    out = tmp_path / "cal.json"
    rc = main(["calibrate", str(tmp_path / "board.png"), "-o", str(out),
               "--surface-offset-mm", "10", "20"])
    assert rc == 0
    cap = capsys.readouterr()
    assert "warning:" in cap.err and "field of view" in cap.err
    assert "reprojection error" in cap.out
    cal = load_calibration(out)
    uv = apply_homography(cal.homography, np.array([[0.010, 0.020]]))
    assert np.linalg.norm(uv - apply_homography(Ht, np.zeros((1, 2)))) <= 2.0


def test_calibrate_reuses_intrinsics_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _board_image(tmp_path / "board.png")
    first = tmp_path / "first.json"
    assert main(["calibrate", str(tmp_path / "board.png"), "--fx", "600", "--fy", "600",
                 "--cx", "319.5", "--cy", "239.5", "-o", str(first)]) == 0
    capsys.readouterr()
    assert main(["calibrate", str(tmp_path / "board.png"), "--intrinsics", str(first),
                 "-o", str(tmp_path / "second.json"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["intrinsics_source"] == "given"


def test_calibrate_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((H, W), 128, np.uint8))
    assert main(["calibrate", str(blank), "-o", str(tmp_path / "x.json")]) == 1
    assert "ChArUco corners" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path / "none.png"), "-o", str(tmp_path / "x.json")]) == 1
    assert "cannot read image" in capsys.readouterr().err
    assert main(["calibrate", "-o", str(tmp_path / "x.json")]) == 1
    assert not (tmp_path / "x.json").exists()


def test_parse_options() -> None:
    assert parse_options(["source=0", "name=cam", "loop=true", "fps=12.5", "path=/a=b"]) == {
        "source": 0, "name": "cam", "loop": True, "fps": 12.5, "path": "/a=b"}
    with pytest.raises(InvalidInputError):
        parse_options(["novalue"])
