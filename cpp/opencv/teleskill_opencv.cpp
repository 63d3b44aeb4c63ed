#include "teleskill_opencv.hpp"

#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace teleskill {
namespace opencv {

tsk_status detect_table(const cv::Mat& image, double side_px, TableFrame& out) {
  if (image.empty() || !(side_px > 0.0)) return TSK_ERR_INVALID_PARAMETER;
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else {
    grey = image;
  }
  auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(grey, dictionary, corners, ids);
  std::array<bool, 4> found{};
  TableFrame frame;
  for (size_t k = 0; k < ids.size(); ++k) {
    if (ids[k] < 0 || ids[k] > 3) continue;
    // The marker centre is where its diagonals cross: projectively exact, unlike the corner mean.
    const auto& q = corners[k];
    const cv::Point2d a(q[0].x, q[0].y), b(q[2].x, q[2].y), c(q[1].x, q[1].y), d(q[3].x, q[3].y);
    const cv::Point2d r = b - a, s = d - c;
    const double den = r.x * s.y - r.y * s.x;
    if (std::fabs(den) < 1e-12) continue;
    const double t = ((c.x - a.x) * s.y - (c.y - a.y) * s.x) / den;
    frame.marker_centres_px[ids[k]] = a + r * t;
    found[ids[k]] = true;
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
