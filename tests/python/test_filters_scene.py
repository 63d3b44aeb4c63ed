"""End-to-end thesis Ch. 6 perception on synthetic camera images: four ArUco markers (drawn and
detected by OpenCV) span the 12.5 cm table square, a disc of known radius is drawn on the
table, the top view is warped by a camera homography; teleskill maps the segmented contour
to table metres through the markers and reports the Table 6.1 metrics. Recovered area ratio
within 1 % and centre within 1 rectified pixel (0.25 mm), as the issue's adapter spec asks.
(The C++ OpenCV adapter itself is not built yet; this exercises the same data path via the CLI.)"""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
if not hasattr(cv2, "aruco"):
    pytest.skip("OpenCV without the aruco module", allow_module_level=True)

REPO = Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))
PX_PER_M = 500 / 0.125  # thesis §6.3.1
TOP = 700  # top-view canvas [px]; markers centred on the corners of a 500 px square at offset 100
MARKER_PX = 60
DISC_GREY = 120


def top_view(disc_centre_m, radius_m):
    top = np.full((TOP, TOP), 255, np.uint8)
    aruco = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    # Marker i sits at rectified corner i: (0,0), (0,500), (500,500), (500,0).
    for i, (cx, cy) in enumerate([(100, 100), (100, 600), (600, 600), (600, 100)]):
        h = MARKER_PX // 2
        top[cy - h:cy + h, cx - h:cx + h] = cv2.aruco.generateImageMarker(aruco, i, MARKER_PX)
    # A marker covering pixels 70…129 is centred at 99.5 in OpenCV's pixel-centre coordinates,
    # so the rectified origin is (99.5, 99.5) in the top view.
    c = (99.5 + disc_centre_m[0] * PX_PER_M, 99.5 + disc_centre_m[1] * PX_PER_M)
    shift = 4  # sub-pixel drawing, 1/16 px
    cv2.circle(top, (round(c[0] * 16), round(c[1] * 16)), round(radius_m * PX_PER_M * 16), DISC_GREY, -1, cv2.LINE_AA, shift)
    return top


def marker_centres(image):
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(image)
    assert ids is not None and sorted(ids.ravel().tolist()) == [0, 1, 2, 3]
    centres = {}
    for i, c in zip(ids.ravel(), corners):
        a, b, cc, d = c.reshape(4, 2).astype(float)
        # Intersection of the diagonals: the projectively exact marker centre.
        t = np.linalg.solve(np.column_stack([cc - a, b - d]), b - a)
        centres[int(i)] = a + t[0] * (cc - a)
    return [centres[i] for i in range(4)]


def contour_metrics(tmp_path, contour, markers, circle):
    path = tmp_path / "contour.csv"
    np.savetxt(path, contour.reshape(-1, 2), delimiter=",", fmt="%d")
    flat = ",".join(f"{v:.17g}" for p in markers for v in p)
    proc = subprocess.run([BIN, "metrics", "contour", "--in", path, "--markers", flat, "--circle", ",".join(map(str, circle))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


CAMERAS = {
    "oblique": [[260, 110], [1010, 160], [1120, 880], [170, 820]],
    "rotated": [[600, 60], [1180, 480], [760, 930], [140, 520]],
    "near-frontal": [[250, 100], [1030, 110], [1020, 890], [240, 880]],
}


@pytest.mark.parametrize("camera", CAMERAS)
@pytest.mark.parametrize("disc", [((0.0625, 0.06), 0.04), ((0.05, 0.07), 0.03)])
def test_disc_area_and_centre_through_markers(tmp_path, camera, disc):
    (centre, radius) = disc
    h = cv2.getPerspectiveTransform(np.float32([[0, 0], [TOP, 0], [TOP, TOP], [0, TOP]]), np.float32(CAMERAS[camera]))
    image = cv2.warpPerspective(top_view(centre, radius), h, (1280, 960), flags=cv2.INTER_LINEAR, borderValue=255)
    markers = marker_centres(image)
    # Segmentation (stand-in for the thesis' U-net): the disc's grey band at the 50 % edge level,
    # opened to drop the thin anti-aliased marker borders.
    mask = ((image > 60) & (image < (DISC_GREY + 255) // 2)).astype(np.uint8) * 255
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    contour = max(contours, key=cv2.contourArea)
    out = contour_metrics(tmp_path, contour, markers, (*centre, radius))
    s = out["shape"]
    offset_px = s["centre_offset"] * PX_PER_M
    print(f"{camera} r={radius}: area ratio {s['area_ratio']:.4f}, centre offset {offset_px:.2f} px")
    assert abs(s["area_ratio"] - 1.0) < 0.01
    assert offset_px < 1.0
    assert abs(s["x_over_y"] - 1.0) < 0.02
    # Canny edges of the mask (the thesis' edge step) sit on the outside of the boundary:
    # the same metrics, with a small outward bias in area.
    edges = cv2.Canny(mask, 50, 150)
    contours, _ = cv2.findContours(edges, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    s_edges = contour_metrics(tmp_path, max(contours, key=cv2.contourArea), markers, (*centre, radius))["shape"]
    assert 0.0 <= s_edges["area_ratio"] - s["area_ratio"] < 0.02
    assert s_edges["centre_offset"] * PX_PER_M < 1.0
