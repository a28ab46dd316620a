"""ChArUco calibration on board images with known ground truth: synthesised with OpenCV (the
printed board warped through a known camera) and rendered by MuJoCo (a textured plane under a
camera with known intrinsics and pose)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from vpec_skills.calibration import (
    REFERENCE_BOARD,
    CharucoBoard,
    attach,
    calibrate,
    detect_board,
    draw_detection,
    guess_intrinsics,
    load_calibration,
    save_calibration,
    surface_transform,
)
from vpec_skills.errors import CalibrationError, InvalidInputError
from vpec_skills.types import FloatArray, Frame, apply_homography

W, H = 640, 480
K_TRUE = np.array([[600.0, 0, (W - 1) / 2], [0, 600.0, (H - 1) / 2], [0, 0, 1]])


def _pose(
    centre: tuple[float, float, float], roll: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """R, t (board -> camera) of a camera at ``centre`` (board frame; z < 0 is above the table)
    looking at the board's middle, rolled by ``roll`` (rad) about its optical axis."""
    c = np.asarray(centre, np.float64)
    z = np.array([0.083, 0.05, 0.0]) - c
    z /= np.linalg.norm(z)
    x0 = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    x = math.cos(roll) * x0 + math.sin(roll) * y0
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ c


def _synth(
    R: np.ndarray, t: np.ndarray, K: np.ndarray = K_TRUE, noise: float = 2.0, seed: int = 0
) -> tuple[np.ndarray, FloatArray]:
    """An RGB image of the reference board seen by (K, R, t), and the true homography."""
    tex, S = REFERENCE_BOARD.render(px_per_square=120, margin_px=60)
    Hc = K @ np.column_stack([R[:, 0], R[:, 1], t])
    Hc = Hc / Hc[2, 2]
    M = Hc @ np.linalg.inv(S)
    img = cv2.warpPerspective(tex, M, (W, H), flags=cv2.INTER_LINEAR, borderValue=150)
    rng = np.random.default_rng(seed)
    img = np.clip(img.astype(np.float64) + rng.normal(0, noise, img.shape), 0, 255)
    img = cv2.GaussianBlur(img.astype(np.uint8), (3, 3), 0.6)
    return np.ascontiguousarray(np.stack([img] * 3, axis=-1)), Hc


def _outline_error(H_est: FloatArray, H_true: FloatArray, board: CharucoBoard) -> float:
    pts = board.outline_m()
    diff = apply_homography(H_est, pts) - apply_homography(H_true, pts)
    return float(np.max(np.linalg.norm(diff, axis=1)))


def test_reference_board_geometry() -> None:
    b = REFERENCE_BOARD
    assert (b.squares_x, b.squares_y, b.dictionary) == (5, 3, "DICT_4X4_1000")
    assert b.size_m == pytest.approx((5 * 0.033295, 3 * 0.033295))
    c = b.corners_m()
    assert c.shape == (8, 2)
    assert c[0] == pytest.approx([0.033295, 0.033295])
    with pytest.raises(InvalidInputError):
        CharucoBoard(marker_m=0.04)
    with pytest.raises(InvalidInputError, match="dictionary"):
        CharucoBoard(dictionary="DICT_9X9_7")


def test_detects_the_printed_board_exactly() -> None:
    img, S = REFERENCE_BOARD.render(px_per_square=100, margin_px=40)
    det = detect_board(img)
    assert det.count == 8 and det.markers == 7
    truth = apply_homography(S, REFERENCE_BOARD.corners_m()[det.ids])
    assert np.max(np.linalg.norm(det.corners - truth, axis=1)) < 0.2


@pytest.mark.parametrize(
    "centre, roll",
    [((0.083, 0.05, -0.35), 0.0), ((0.0, 0.2, -0.35), 0.4), ((0.25, -0.1, -0.3), -0.7)],
)
def test_synthetic_pose_and_homography_with_known_intrinsics(
    centre: tuple[float, float, float], roll: float
) -> None:
    R, t = _pose(centre, roll)
    img, H_true = _synth(R, t)
    res = calibrate(img, K=K_TRUE)
    assert res.intrinsics_source == "given"
    assert res.reprojection_error_px <= 1.0
    assert res.homography_error_px <= 1.0
    assert _outline_error(res.calibration.homography, H_true, REFERENCE_BOARD) <= 2.0
    assert res.calibration.tvec is not None
    assert np.linalg.norm(res.calibration.tvec - t) < 0.01
    assert res.calibration.rvec is not None
    R_est = cv2.Rodrigues(res.calibration.rvec)[0]
    angle = math.degrees(np.arccos(np.clip((np.trace(R_est.T @ R) - 1) / 2, -1, 1)))
    assert angle < 1.5
    assert not res.warnings


def test_single_image_without_intrinsics_warns_but_keeps_homography() -> None:
    R, t = _pose((0.15, 0.15, -0.38), 0.3)
    img, H_true = _synth(R, t)
    res = calibrate(img)
    assert res.intrinsics_source == "guessed"
    assert any("field of view" in w for w in res.warnings)
    assert _outline_error(res.calibration.homography, H_true, REFERENCE_BOARD) <= 2.0
    assert np.allclose(res.calibration.K, guess_intrinsics(W, H))


def test_intrinsics_from_several_views() -> None:
    views = [
        ((0.083, 0.05, -0.30), 0.0),
        ((0.08, 0.25, -0.30), 0.3),
        ((0.08, -0.15, -0.28), -0.4),
        ((-0.12, 0.05, -0.3), 1.2),
        ((0.28, 0.08, -0.27), -1.0),
        ((-0.06, 0.2, -0.34), 0.8),
        ((0.22, -0.1, -0.25), 2.0),
    ]
    imgs = [_synth(*_pose(c, r), seed=i)[0] for i, (c, r) in enumerate(views)]
    H_true = _synth(*_pose(*views[0]))[1]
    res = calibrate(imgs[0], intrinsics_images=imgs[1:])
    assert res.intrinsics_source == "calibrated"
    assert res.intrinsics_rms_px is not None and res.intrinsics_rms_px < 1.0
    K = res.calibration.K
    assert K[0, 0] == pytest.approx(600, rel=0.05) and K[1, 1] == pytest.approx(600, rel=0.05)
    assert K[0, 2] == pytest.approx(319.5, abs=15) and K[1, 2] == pytest.approx(239.5, abs=15)
    assert res.reprojection_error_px <= 1.0
    assert _outline_error(res.calibration.homography, H_true, REFERENCE_BOARD) <= 2.0


def test_no_board_is_a_clear_error() -> None:
    blank = np.full((H, W, 3), 128, np.uint8)
    with pytest.raises(CalibrationError, match="ChArUco corners"):
        calibrate(blank)
    other = CharucoBoard(dictionary="DICT_6X6_250")
    img, _ = _synth(*_pose((0.083, 0.05, -0.35)))
    with pytest.raises(CalibrationError):
        detect_board(img, other)


def test_save_load_round_trip_and_surface_offset(tmp_path: Path) -> None:
    R, t = _pose((0.1, 0.0, -0.35), 0.1)
    img, H_true = _synth(R, t)
    S = surface_transform((0.02, -0.01), 0.0)
    res = calibrate(img, K=K_TRUE, surface_from_board=S)
    path = save_calibration(tmp_path / "cal" / "cam0.json", res)
    doc = json.loads(path.read_text())
    assert doc["format"] == "vpec-skills-calibration"
    assert doc["reprojection_error_px"] == pytest.approx(res.reprojection_error_px)
    cal = load_calibration(path)
    assert np.allclose(cal.homography, res.calibration.homography)
    assert np.allclose(cal.K, K_TRUE)
    assert (cal.width, cal.height) == (W, H)
    # surface point (0.02, -0.01) is the board's origin
    uv = apply_homography(cal.homography, np.array([[0.02, -0.01]]))
    assert np.linalg.norm(uv - apply_homography(H_true, np.zeros((1, 2)))) < 2.0
    frame = attach(Frame(image=img, timestamp=1.0), cal)
    assert frame.homography is not None and frame.intrinsics is not None
    with pytest.raises(CalibrationError, match="recalibrate"):
        attach(Frame(image=img[:100], timestamp=1.0), cal)
    out = draw_detection(img, res)
    assert out.shape == img.shape and not np.array_equal(out, img)


def test_load_calibration_errors(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="vpec calibrate"):
        load_calibration(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    with pytest.raises(CalibrationError):
        load_calibration(bad)
    bad.write_text('{"fx": 1}')
    with pytest.raises(CalibrationError):
        load_calibration(bad)


def _mujoco_scene(
    tmp_path: Path, cam_pos: tuple[float, ...], cam_xyaxes: tuple[float, ...], fovy: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A plane carrying the board texture at world (0.1, 0.2), and one camera."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    mujoco = pytest.importorskip("mujoco")
    ppsq, margin = 160, 80
    tex, S = REFERENCE_BOARD.render(px_per_square=ppsq, margin_px=margin)
    cv2.imwrite(str(tmp_path / "board.png"), tex)
    s = S[0, 0]
    a, b = tex.shape[1] / s / 2, tex.shape[0] / s / 2
    px, py = 0.1, 0.2
    xml = f"""<mujoco>
      <asset>
        <texture name="board" type="2d" file="{tmp_path / 'board.png'}"/>
        <material name="board" texture="board" texrepeat="1 1" texuniform="false"
                  specular="0" shininess="0" reflectance="0"/>
      </asset>
      <visual>
        <global offwidth="{W}" offheight="{H}"/>
        <headlight ambient="1 1 1" diffuse="0 0 0" specular="0 0 0"/>
      </visual>
      <worldbody>
        <geom type="plane" pos="{px} {py} 0" size="{a} {b} 0.01" material="board"/>
        <camera name="cam" pos="{' '.join(map(str, cam_pos))}"
                xyaxes="{' '.join(map(str, cam_xyaxes))}" fovy="{fovy}"/>
      </worldbody>
    </mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, H, W) as r:
        r.update_scene(d, camera="cam")
        rgb = np.ascontiguousarray(r.render())
    # MuJoCo maps texture column -> +x and texture row -> -y across the whole plane
    off = margin / s

    def board_to_world(p: np.ndarray) -> np.ndarray:
        x = p[:, 0] + off - a + px
        y = -(p[:, 1] + off) + b + py
        return np.column_stack([x, y, np.zeros(len(p))])

    f = (H / 2) / math.tan(math.radians(fovy) / 2)
    K = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]])
    xmat = d.cam_xmat[0].reshape(3, 3)
    xpos = d.cam_xpos[0]

    def project(p_board: np.ndarray) -> np.ndarray:
        c = (board_to_world(p_board) - xpos) @ xmat
        X, Y, Z = c[:, 0], -c[:, 1], -c[:, 2]
        return np.column_stack([K[0, 0] * X / Z + K[0, 2], K[1, 1] * Y / Z + K[1, 2]])

    grid = np.stack(np.meshgrid(np.linspace(0, 0.17, 5), np.linspace(0, 0.1, 4)), -1).reshape(-1, 2)
    H_true, _ = cv2.findHomography(grid, project(grid), 0)
    return rgb, K, H_true / H_true[2, 2]


@pytest.mark.parametrize(
    "cam_pos, xyaxes, fovy",
    [
        ((0.183, 0.15, 0.45), (1, 0, 0, 0, 1, 0), 42.0),
        ((0.18, -0.12, 0.38), (1, 0, 0, 0, 0.8, 0.6), 50.0),
    ],
)
def test_mujoco_rendered_board(
    tmp_path: Path, cam_pos: tuple[float, ...], xyaxes: tuple[float, ...], fovy: float
) -> None:
    rgb, K, H_true = _mujoco_scene(tmp_path, cam_pos, xyaxes, fovy)
    res = calibrate(rgb, K=K)
    assert res.detection.count >= 6
    assert res.reprojection_error_px <= 1.0
    assert _outline_error(res.calibration.homography, H_true, REFERENCE_BOARD) <= 2.0
    corners_true = apply_homography(H_true, REFERENCE_BOARD.corners_m()[res.detection.ids])
    assert np.max(np.linalg.norm(res.detection.corners - corners_true, axis=1)) <= 1.5


def test_paths_expand_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    img, _ = _synth(*_pose((0.083, 0.05, -0.35)))
    save_calibration("~/cam.json", calibrate(img, K=K_TRUE))
    assert (tmp_path / "cam.json").is_file()
    assert load_calibration("~/cam.json").width == W
