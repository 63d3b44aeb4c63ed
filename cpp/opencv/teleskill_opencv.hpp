// teleskill OpenCV adapter: camera images → teleskill perception geometry.
//
// OpenCV does the image work (ArUco detection, thresholding, Canny edges, contours); teleskill
// does the geometry (normalised-DLT homography, thesis eqs 6.1–6.5; Table 6.1 shape metrics)
// through its C ABI, so the numbers match what the Rust core and the Python bindings compute.
#ifndef TELESKILL_OPENCV_HPP
#define TELESKILL_OPENCV_HPP

#include <teleskill/teleskill.h>

#include <opencv2/core.hpp>

#include <array>
#include <vector>

namespace teleskill {
namespace opencv {

/// The table frame found from four ArUco markers (ids 0..3 of DICT_4X4_50, placed at the
/// corners of a square in the order top-left, top-right, bottom-right, bottom-left).
struct TableFrame {
  /// Marker centres in the image [px], ordered by id.
  std::array<cv::Point2d, 4> marker_centres_px;
  /// Homography image px → rectified table px (row-major, h33 = 1).
  std::array<double, 9> image_to_table;
  /// Side of the rectified square between marker centres [px].
  double side_px = 0.0;
};

/// One ArUco marker: its DICT_4X4_50 id and corners [px], clockwise from the marker's own
/// top-left corner (OpenCV's order; integer coordinates at pixel centres).
struct Marker {
  int id = -1;
  std::array<cv::Point2d, 4> corners;
  /// Where the diagonals cross (projectively exact, unlike the corner mean).
  cv::Point2d centre() const;
};

/// Detects the DICT_4X4_50 markers in `image` (8-bit, grey or BGR) with OpenCV's aruco module,
/// corners refined to sub-pixel (CORNER_REFINE_SUBPIX), sorted by id. The same job as
/// teleskill's own detector (Rust `teleskill_filters::aruco`, used by `teleskill demo dough`).
tsk_status detect_markers(const cv::Mat& image, std::vector<Marker>& out);

/// Detects the four markers in `image` (8-bit, grey or BGR) and computes the homography to a
/// rectified `side_px` × `side_px` square (thesis: 500 px for the 12.5 cm table square).
/// TSK_ERR_DEGENERATE when fewer than the four markers are found or they are collinear.
tsk_status detect_table(const cv::Mat& image, double side_px, TableFrame& out);

/// Maps image points through a row-major homography.
std::vector<cv::Point2d> map_points(const std::array<double, 9>& h, const std::vector<cv::Point2d>& points);

/// Segmentation → edges → contour: thresholds `image` at `threshold` (or uses it directly when
/// it is already a 0/255 mask and threshold < 0), runs Canny, takes the largest external
/// contour, and returns its points in image px. TSK_ERR_DEGENERATE when no contour is found.
tsk_status largest_contour(const cv::Mat& image, double threshold, std::vector<cv::Point2d>& contour_px);

/// Table 6.1 shape metrics of a contour (image px) mapped to the table frame, against a circle
/// of `radius_table` centred at `centre_table` (rectified table px).
tsk_status shape_metrics(const TableFrame& table, const std::vector<cv::Point2d>& contour_px, cv::Point2d centre_table,
                         double radius_table, tsk_shape_metrics& out);

}  // namespace opencv
}  // namespace teleskill

#endif
