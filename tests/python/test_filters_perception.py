"""Perception geometry against OpenCV on identical data: findHomography (method 0) ≤1e-9
relative; contourArea/moments on contours from findContours, and moments(binaryImage=True)
on masks; pixel→table mapping of the thesis setup; Table 6.1 shape metrics of a drawn disc;
eq 8.1; degenerate inputs are clear errors."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

REPO = Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))


def teleskill(*args, check=True):
    proc = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    if check:
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)
    return proc


def homography(tmp_path, src, dst, check=True):
    path = tmp_path / "pts.csv"
    np.savetxt(path, np.hstack([src, dst]), delimiter=",", fmt="%.17g", header="x,y,u,v", comments="")
    out = teleskill("metrics", "homography", "--in", path, check=check)
    return np.array(out["homography"]) if check else out


def f32(a):
    """OpenCV's findHomography converts its inputs to float32 first (calib3d fundam.cpp,
    `convertTo(p, CV_32F)`), so peer data must be exactly representable in float32 for a
    1e-9 comparison (ArUco corners are float32 anyway)."""
    return np.asarray(a, np.float32).astype(np.float64)


def random_quad(rng):
    # A convex, perspective-looking quadrilateral of ArUco marker centres in a 1280×720 image.
    base = np.array([[200.0, 120.0], [180.0, 620.0], [1100.0, 650.0], [1050.0, 90.0]])
    return f32(base + rng.uniform(-60, 60, base.shape))


@pytest.mark.parametrize("seed", range(8))
def test_homography_four_points_matches_opencv(tmp_path, seed):
    rng = np.random.default_rng(seed)
    src = random_quad(rng)
    dst = np.array([[0.0, 0.0], [0.0, 500.0], [500.0, 500.0], [500.0, 0.0]])
    ours = homography(tmp_path, src, dst)
    ref, _ = cv2.findHomography(src, dst, 0)
    rel = np.max(np.abs(ours - ref)) / np.max(np.abs(ref))
    print(f"homography 4pt seed {seed}: max rel err {rel:.3e}")
    assert rel <= 1e-9
    # Both send the markers exactly to the rectified corners.
    mapped = cv2.perspectiveTransform(src.reshape(-1, 1, 2), ours).reshape(-1, 2)
    assert np.max(np.abs(mapped - dst)) < 1e-9


def test_homography_many_exact_points_matches_opencv(tmp_path):
    rng = np.random.default_rng(42)
    truth = np.array([[0.8, 0.1, 20.0], [-0.05, 1.1, -8.0], [1e-4, 3e-4, 1.0]])
    src = f32(rng.uniform(0, 640, (12, 2)))
    dst = cv2.perspectiveTransform(src.reshape(-1, 1, 2), truth).reshape(-1, 2)
    # Exact doubles: the normalised DLT recovers the generating map.
    ours = homography(tmp_path, src, dst)
    assert np.max(np.abs(ours - truth)) / np.max(np.abs(truth)) <= 1e-9
    # float32-rounded targets (OpenCV's input precision), an over-determined set: OpenCV refines
    # its DLT by Levenberg–Marquardt on the reprojection error, we keep the algebraic optimum in
    # normalised coordinates. Different estimators, so 1e-9 is not expected here; they agree to
    # the level of the float32 rounding noise (measured ≈5e-8).
    dst32 = f32(dst)
    ours32 = homography(tmp_path, src, dst32)
    ref, _ = cv2.findHomography(src, dst32, 0)
    rel = np.max(np.abs(ours32 - ref)) / np.max(np.abs(ref))
    print(f"homography 12pt: max rel err vs OpenCV {rel:.3e}")
    assert rel <= 1e-6


def test_homography_degenerate_inputs_are_errors(tmp_path):
    dst = np.array([[0.0, 0.0], [0.0, 500.0], [500.0, 500.0], [500.0, 0.0]])
    collinear = np.array([[0.0, 0.0], [100.0, 100.0], [200.0, 200.0], [0.0, 300.0]])
    proc = homography(tmp_path, collinear, dst, check=False)
    assert proc.returncode != 0 and "collinear" in proc.stderr
    proc = homography(tmp_path, dst[:3], dst[:3], check=False)
    assert proc.returncode != 0 and "need at least 4" in proc.stderr


def disc_mask(size, centre, axes, angle=0.0):
    img = np.zeros((size, size), np.uint8)
    cv2.ellipse(img, (int(centre[0]), int(centre[1])), (int(axes[0]), int(axes[1])), angle, 0, 360, 255, -1)
    return img


def largest_contour(mask):
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return max(contours, key=cv2.contourArea)


@pytest.mark.parametrize("axes,angle", [((120, 120), 0.0), ((150, 90), 30.0), ((60, 170), -65.0)])
def test_contour_moments_match_opencv(tmp_path, axes, angle):
    mask = disc_mask(500, (250, 240), axes, angle)
    contour = largest_contour(mask)
    path = tmp_path / "contour.csv"
    np.savetxt(path, contour.reshape(-1, 2), delimiter=",", fmt="%d", header="x,y", comments="")
    ours = teleskill("metrics", "contour", "--in", path)
    ref = cv2.moments(contour)
    assert abs(ours["area"] - cv2.contourArea(contour)) <= 1e-9 * ref["m00"]
    worst = 0.0
    for key in ["m00", "m10", "m01", "m20", "m11", "m02", "mu20", "mu11", "mu02"]:
        # Relative to the moment itself, or for central moments near 0 (μ11 of an axis-aligned
        # shape) to the scale of the second moments, m00·(extent)².
        scale = max(abs(ref[key]), abs(ref["mu20"]) + abs(ref["mu02"])) if key.startswith("mu") else abs(ref[key])
        rel = abs(ours["moments"][key] - ref[key]) / scale
        worst = max(worst, rel)
        assert rel <= 1e-9, (key, ours["moments"][key], ref[key])
    print(f"contour moments {axes} {angle}: max rel err vs OpenCV {worst:.3e}")
    # Principal axis: the drawn ellipse's rotation (OpenCV angle is clockwise-positive in image
    # coordinates, which is counter-clockwise in the x-right/y-down frame used here).
    if axes[0] != axes[1]:
        major_angle = np.deg2rad(angle if axes[0] > axes[1] else angle + 90.0)
        diff = (ours["orientation"] - major_angle + np.pi / 2) % np.pi - np.pi / 2
        assert abs(diff) < 0.02
        assert abs(ours["major_axis"] / ours["minor_axis"] - max(axes) / min(axes)) < 0.03


def test_mask_moments_match_opencv(tmp_path):
    mask = disc_mask(300, (140, 170), (80, 50), 20.0)
    path = tmp_path / "mask.u8"
    mask.tofile(path)
    ours = teleskill("metrics", "mask", "--in", path, "--width", 300, "--height", 300)
    ref = cv2.moments(mask, binaryImage=True)
    worst = 0.0
    for key in ["m00", "m10", "m01", "m20", "m11", "m02", "mu20", "mu11", "mu02"]:
        rel = abs(ours["moments"][key] - ref[key]) / abs(ref[key])
        worst = max(worst, rel)
        assert rel <= 1e-9, key
    print(f"mask moments: max rel err vs OpenCV {worst:.3e}")
    assert abs(ours["centroid"][0] - ref["m10"] / ref["m00"]) < 1e-9


def test_thesis_table_mapping_and_shape_metrics(tmp_path):
    """A 40 mm-radius disc drawn on the rectified 500 px = 125 mm table, seen through a
    perspective camera; markers → homography → contour mapped to mm → Table 6.1 metrics."""
    corners = np.array([[0.0, 0.0], [0.0, 500.0], [500.0, 500.0], [500.0, 0.0]])
    markers = np.array([[310.0, 140.0], [260.0, 690.0], [980.0, 700.0], [900.0, 110.0]])
    table_to_image = cv2.getPerspectiveTransform(corners.astype(np.float32), markers.astype(np.float32))
    px_per_mm = 500.0 / 125.0
    radius_mm, centre_mm = 40.0, (62.5, 60.0)
    top = disc_mask(500, (centre_mm[0] * px_per_mm, centre_mm[1] * px_per_mm), (radius_mm * px_per_mm,) * 2)
    camera = cv2.warpPerspective(top, table_to_image, (1280, 800), flags=cv2.INTER_NEAREST)
    contour = largest_contour(camera).reshape(-1, 2).astype(float)
    H = homography(tmp_path, markers, corners)
    rectified = cv2.perspectiveTransform(contour.reshape(-1, 1, 2), H).reshape(-1, 2)
    mm = rectified / px_per_mm
    path = tmp_path / "mm.csv"
    np.savetxt(path, mm, delimiter=",", fmt="%.17g")
    ours = teleskill("metrics", "contour", "--in", path, "--circle", f"{centre_mm[0]},{centre_mm[1]},{radius_mm}")
    s = ours["shape"]
    assert abs(s["area_ratio"] - 1.0) < 0.02, s
    assert s["x_error"] < 1.0 and s["y_error"] < 1.0, s  # mm; the pixel grid is 0.25 mm
    assert abs(s["x_over_y"] - 1.0) < 0.02
    assert s["centre_offset"] < 0.5
    # Shape metrics are consistent with OpenCV's area of the same mapped contour.
    assert abs(ours["area"] - cv2.contourArea(mm.astype(np.float32))) < 1e-3 * ours["area"]


def test_zero_area_contour_and_empty_mask_are_errors(tmp_path):
    path = tmp_path / "line.csv"
    np.savetxt(path, np.array([[0, 0], [5, 5], [10, 10]]), delimiter=",", fmt="%d")
    proc = teleskill("metrics", "contour", "--in", path, check=False)
    assert proc.returncode != 0 and "zero area" in proc.stderr
    empty = tmp_path / "empty.u8"
    np.zeros((20, 20), np.uint8).tofile(empty)
    proc = teleskill("metrics", "mask", "--in", empty, "--width", 20, "--height", 20, check=False)
    assert proc.returncode != 0 and "no foreground" in proc.stderr


def test_ultrasound_deviation_and_thickness(tmp_path):
    assert teleskill("metrics", "ultrasound", "--width", 640, "--centre-x", 320)["delta_r"] == 0.0
    assert abs(teleskill("metrics", "ultrasound", "--width", 640, "--centre-x", 400)["delta_r"] - 0.25) < 1e-15
    assert teleskill("metrics", "ultrasound", "--width", 0, "--centre-x", 1, check=False).returncode != 0
    h = np.random.default_rng(9).normal(3.0, 0.3, 200)
    path = tmp_path / "h.csv"
    np.savetxt(path, h, fmt="%.17g")
    t = teleskill("metrics", "thickness", "--in", path)
    assert abs(t["mean"] - h.mean()) < 1e-12 and abs(t["variance"] - h.var(ddof=1)) < 1e-12
