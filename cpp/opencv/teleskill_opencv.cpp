#include "teleskill_opencv.hpp"

#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace teleskill {
namespace opencv {

cv::Point2d Marker::centre() const {
  const cv::Point2d a = corners[0], b = corners[1], c = corners[2], d = corners[3];
  const cv::Point2d r = c - a, s = d - b;
  const double den = r.x * s.y - r.y * s.x;
  if (std::fabs(den) < 1e-12) return (a + c) * 0.5;
  const double t = ((b.x - a.x) * s.y - (b.y - a.y) * s.x) / den;
  return a + r * t;
}

tsk_status detect_markers(const cv::Mat& image, std::vector<Marker>& out) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return TSK_ERR_INVALID_PARAMETER;
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else {
    grey = image;
  }
  auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  auto params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(grey, dictionary, corners, ids, params);
  out.clear();
  for (size_t k = 0; k < ids.size(); ++k) {
    Marker m;
    m.id = ids[k];
    for (int c = 0; c < 4; ++c) m.corners[c] = cv::Point2d(corners[k][c].x, corners[k][c].y);
    out.push_back(m);
  }
  std::sort(out.begin(), out.end(), [](const Marker& a, const Marker& b) { return a.id < b.id; });
  return TSK_OK;
}

tsk_status detect_table(const cv::Mat& image, double side_px, TableFrame& out) {
  if (image.empty() || !(side_px > 0.0)) return TSK_ERR_INVALID_PARAMETER;
  std::vector<Marker> markers;
  const tsk_status ds = detect_markers(image, markers);
  if (ds != TSK_OK) return ds;
  TableFrame frame;
  std::array<bool, 4> found{};
  for (const auto& m : markers) {
    if (m.id < 0 || m.id > 3) continue;
    frame.marker_centres_px[m.id] = m.centre();
    found[m.id] = true;
  }
  if (!std::all_of(found.begin(), found.end(), [](bool f) { return f; })) return TSK_ERR_DEGENERATE;
  const double src[8] = {frame.marker_centres_px[0].x, frame.marker_centres_px[0].y, frame.marker_centres_px[1].x,
                         frame.marker_centres_px[1].y, frame.marker_centres_px[2].x, frame.marker_centres_px[2].y,
                         frame.marker_centres_px[3].x, frame.marker_centres_px[3].y};
  const double dst[8] = {0, 0, side_px, 0, side_px, side_px, 0, side_px};
  tsk_status s = tsk_homography_from_points(src, dst, frame.image_to_table.data());
  if (s != TSK_OK) return s;
  frame.side_px = side_px;
  out = frame;
  return TSK_OK;
}

std::vector<cv::Point2d> map_points(const std::array<double, 9>& h, const std::vector<cv::Point2d>& points) {
  std::vector<cv::Point2d> mapped;
  mapped.reserve(points.size());
  for (const auto& p : points) {
    const double w = h[6] * p.x + h[7] * p.y + h[8];
    mapped.emplace_back((h[0] * p.x + h[1] * p.y + h[2]) / w, (h[3] * p.x + h[4] * p.y + h[5]) / w);
  }
  return mapped;
}

tsk_status largest_contour(const cv::Mat& image, double threshold, std::vector<cv::Point2d>& contour_px) {
  if (image.empty()) return TSK_ERR_INVALID_PARAMETER;
  cv::Mat grey, mask, edges;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else {
    grey = image;
  }
  if (threshold >= 0) {
    cv::threshold(grey, mask, threshold, 255, cv::THRESH_BINARY);
  } else {
    mask = grey;
  }
  cv::Canny(mask, edges, 50, 150);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(edges, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  if (contours.empty()) return TSK_ERR_DEGENERATE;
  const auto& best = *std::max_element(contours.begin(), contours.end(), [](const auto& a, const auto& b) {
    return std::fabs(cv::contourArea(a)) < std::fabs(cv::contourArea(b));
  });
  contour_px.clear();
  for (const auto& p : best) contour_px.emplace_back(p.x, p.y);
  return contour_px.size() >= 3 ? TSK_OK : TSK_ERR_DEGENERATE;
}

tsk_status shape_metrics(const TableFrame& table, const std::vector<cv::Point2d>& contour_px, cv::Point2d centre_table,
                         double radius_table, tsk_shape_metrics& out) {
  const auto mapped = map_points(table.image_to_table, contour_px);
  std::vector<double> xy;
  xy.reserve(2 * mapped.size());
  for (const auto& p : mapped) {
    xy.push_back(p.x);
    xy.push_back(p.y);
  }
  const double c[2] = {centre_table.x, centre_table.y};
  return tsk_shape_metrics_of_contour(xy.data(), mapped.size(), c, radius_table, &out);
}

}  // namespace opencv
}  // namespace teleskill
