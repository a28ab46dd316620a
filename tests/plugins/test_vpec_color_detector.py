"""Tests of the colour detector plugin on synthetic images (and one sim frame when available)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from vpec_color.detector import PRESETS, ColorDetector, hsv_mask

from vpec_skills.errors import InvalidInputError
from vpec_skills.registry import load_detector
from vpec_skills.types import Frame

H_PX_PER_M = 1000.0
HOM = np.array([[H_PX_PER_M, 0, 0], [0, H_PX_PER_M, 0], [0, 0, 1.0]])


def _scene() -> np.ndarray:
    img = np.full((200, 300, 3), 235, np.uint8)
    cv2.circle(img, (80, 100), 9, (184, 115, 51), -1)  # penny-coloured disc, 19 mm at 1 px/mm
    cv2.circle(img, (220, 60), 9, (40, 180, 60), -1)  # green disc
    cv2.rectangle(img, (150, 140), (164, 150), (20, 20, 25), -1)  # microSD-sized dark card
    cv2.rectangle(img, (200, 120), (260, 180), (45, 45, 50), -1)  # a big dark suction cup
    cv2.circle(img, (250, 116), 5, (184, 115, 51), -1)  # small orange blob touching the cup
    return img


def test_penny_preset_finds_the_disc_with_mask_and_box() -> None:
    det = ColorDetector(preset="penny")
    dets = det.detect(Frame(_scene(), 0.0, homography=HOM))
    assert len(dets) >= 1
    d = dets[0]
    assert d.label == "penny"
    assert d.centroid == pytest.approx((80, 100), abs=0.5)
    assert d.mask is not None and 200 < d.mask.sum() < 320
    assert d.box == pytest.approx((71, 91, 89, 109), abs=1)


def test_blob_touching_the_gripper_is_ignored() -> None:
    det = ColorDetector(preset="penny", size_m=(0.01, 0.01), area_tolerance=5.0)
    cents = [d.centroid for d in det.detect(Frame(_scene(), 0.0, homography=HOM))]
    assert all(abs(c[0] - 250) > 5 for c in cents)
    det2 = ColorDetector(preset="penny", size_m=(0.01, 0.01), area_tolerance=5.0,
                         exclude_gripper=False)
    cents2 = [d.centroid for d in det2.detect(Frame(_scene(), 0.0, homography=HOM))]
    assert any(abs(c[0] - 250) < 2 for c in cents2)


def test_a_blob_touching_only_the_robots_silhouette_is_found_beside_it() -> None:
    img = _scene()
    cv2.rectangle(img, (40, 20), (64, 44), (45, 45, 50), -1)  # a dark fingertip (big enough)
    cv2.rectangle(img, (65, 27), (114, 40), (20, 20, 25), -1)  # a dark AA-sized bar against it
    f = Frame(img, 0.0, homography=HOM)
    det = ColorDetector(preset="aa_battery")
    assert not any(abs(d.centroid[0] - 90) < 3 for d in det.detect(f))
    robot = np.zeros(img.shape[:2], bool)
    robot[18:47, 38:66] = True  # the fingertip's silhouette from kinematics
    found = det.detect_beside(f, robot)
    assert found and found[0].centroid == pytest.approx((90, 33.5), abs=1.0)
    with pytest.raises(InvalidInputError, match="robot mask shape"):
        det.detect_beside(f, robot[:10])


def test_dark_card_told_from_the_dark_cup_by_surface_area() -> None:
    det = ColorDetector(preset="microsd_card")
    dets = det.detect(Frame(_scene(), 0.0, homography=HOM))
    assert len(dets) == 1
    assert dets[0].centroid == pytest.approx((157, 145), abs=0.5)


def test_a_large_dark_object_is_not_taken_for_the_gripper() -> None:
    img = np.full((200, 300, 3), 235, np.uint8)
    cv2.rectangle(img, (40, 150), (89, 163), (20, 20, 25), -1)  # AA battery, 50 x 14 mm
    cv2.rectangle(img, (150, 0), (199, 13), (20, 20, 25), -1)  # as big, but entering the view
    cv2.rectangle(img, (200, 60), (280, 140), (45, 45, 50), -1)  # a cup far too big
    dets = ColorDetector(preset="aa_battery").detect(Frame(img, 0.0, homography=HOM))
    assert len(dets) == 1
    assert dets[0].centroid == pytest.approx((64.5, 156.5), abs=0.5)


def test_size_filter_uses_the_homography() -> None:
    far = HOM.copy()
    far[:2] *= 0.5  # half the pixels per metre: the same blob covers 4x the surface
    det = ColorDetector(preset="penny")
    assert det.detect(Frame(_scene(), 0.0, homography=HOM))
    assert not det.detect(Frame(_scene(), 0.0, homography=far))


def test_custom_ranges_hue_wrap_exclude_mask_and_roi() -> None:
    img = np.full((60, 60, 3), 200, np.uint8)
    img[10:20, 10:20] = (220, 20, 20)
    img[40:50, 40:50] = (220, 20, 20)
    ranges = "[[[170, 150, 80], [5, 255, 255]]]"
    det = ColorDetector(ranges=ranges, label="red")
    dets = det.detect(Frame(img, 0.0))
    assert {d.label for d in dets} == {"red"} and len(dets) == 2
    ex = np.zeros((60, 60), bool)
    ex[35:, 35:] = True
    assert len(ColorDetector(ranges=ranges, exclude_mask=ex).detect(Frame(img, 0.0))) == 1
    roi = ColorDetector(ranges=ranges, roi_m="0,0,0.03,0.03", size_m="0.01x0.01")
    got = roi.detect(Frame(img, 0.0, homography=HOM))
    assert len(got) == 1 and got[0].centroid == pytest.approx((14.5, 14.5))


def test_nothing_found_and_bad_options() -> None:
    det = ColorDetector(preset="small_green_pill")
    assert det.detect(Frame(np.full((40, 40, 3), 240, np.uint8), 0.0)) == []
    with pytest.raises(InvalidInputError, match="presets"):
        ColorDetector(preset="pennny")
    with pytest.raises(InvalidInputError, match="preset or HSV"):
        ColorDetector()
    with pytest.raises(InvalidInputError, match="hue"):
        ColorDetector(ranges=[[(200, 0, 0), (10, 255, 255)]])
    with pytest.raises(InvalidInputError, match="JSON"):
        ColorDetector(ranges="[[")


def test_describe_says_what_was_sought_and_why_blobs_were_dropped() -> None:
    det = ColorDetector(preset="penny", size_m=(0.01, 0.01), area_tolerance=1.5)
    assert det.detect(Frame(_scene(), 0.0, homography=HOM)) == []
    text = det.describe()
    assert "'penny'" in text and "[5, 120, 90]-[19, 255, 255]" in text
    assert "10 x 10 mm" in text and "anywhere in the image" in text
    assert det.last_rejected == {"too large for the footprint": 1, "touching the gripper": 1}
    assert "touching the gripper 1" in text
    det.detect(Frame(np.full((40, 40, 3), 240, np.uint8), 0.0))
    assert det.describe().endswith("no pixels of that colour")
    roi = ColorDetector(ranges="[[[0, 0, 0], [179, 255, 40]]]", roi_m="0,0,0.03,0.03")
    assert "within roi_m 0, 0, 0.03, 0.03 m" in roi.describe()


def test_hsv_mask_and_presets_are_sane() -> None:
    img = np.zeros((2, 2, 3), np.uint8)
    img[0, 0] = (184, 115, 51)
    m = hsv_mask(img, PRESETS["penny"].ranges)
    assert m[0, 0] and not m[1, 1]
    assert all(p.area_m2 > 0 for p in PRESETS.values())


def test_loads_through_the_registry() -> None:
    det = load_detector("color", preset="washer")
    assert isinstance(det, ColorDetector) and det.label == "washer"


@pytest.mark.slow
def test_finds_the_penny_in_the_sim() -> None:
    pytest.importorskip("mujoco")
    from vpec_skills.registry import load_camera, load_driver
    from vpec_skills.types import apply_homography

    drv = load_driver("sim", scene="grasp_penny", seed=0)
    with load_camera("sim", driver=drv, view=0) as cam:
        f = cam.read()
    x, y, *_ = drv.ground_truth().objects["penny"]  # type: ignore[attr-defined]
    assert f.homography is not None
    true = apply_homography(f.homography, [[x, y]])[0]
    dets = load_detector("color", preset="penny").detect(f)
    assert dets and np.hypot(*(np.asarray(dets[0].centroid) - true)) < 2.0
