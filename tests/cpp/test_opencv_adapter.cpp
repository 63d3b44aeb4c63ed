// OpenCV adapter on synthetic camera images made with OpenCV itself: four ArUco markers
// (cv::aruco::drawMarker) at the corners of a 500 px table square and a bright disc of known
// radius, seen through a tilted-camera homography (cv::warpPerspective). The adapter must
// recover the disc's area ratio within 1 % and its centre within 1 px of the truth.
#include "teleskill_opencv.hpp"

#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tsk_check.h"

// Table image: grey background, markers 0..3 centred at (150,150), (650,150), (650,650), (150,650)
// on white quiet zones, a disc of `radius` at `centre`.
static cv::Mat make_table(cv::Point2d centre, double radius) {
  cv::Mat table(800, 800, CV_8UC1, cv::Scalar(110));
  auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  const cv::Point centres[4] = {{150, 150}, {650, 150}, {650, 650}, {150, 650}};
  for (int id = 0; id < 4; ++id) {
    cv::Mat marker;
    cv::aruco::drawMarker(dictionary, id, 80, marker, 1);
    cv::rectangle(table, cv::Rect(centres[id].x - 60, centres[id].y - 60, 120, 120), cv::Scalar(255), cv::FILLED);
    marker.copyTo(table(cv::Rect(centres[id].x - 40, centres[id].y - 40, 80, 80)));
  }
  cv::circle(table, cv::Point(static_cast<int>(std::lround(centre.x * 16)), static_cast<int>(std::lround(centre.y * 16))),
             static_cast<int>(std::lround(radius * 16)), cv::Scalar(235), cv::FILLED, cv::LINE_AA, 4);
  return table;
}

int main() {
  struct Case {
    cv::Point2d centre;  // in table-image px
    double radius;
    double tilt;         // perspective strength
  };
  const Case cases[] = {{{400, 420}, 150, 0.0}, {{380, 400}, 140, 3e-4}, {{420, 380}, 160, 1.5e-4}};
  for (const auto& c : cases) {
    cv::Mat table = make_table(c.centre, c.radius);
    // camera: rotate a little, scale, shift, and tilt (projective row)
    cv::Matx33d cam(0.9 * std::cos(0.15), -0.9 * std::sin(0.15), 80, 0.9 * std::sin(0.15), 0.9 * std::cos(0.15), 40, c.tilt,
                    c.tilt * 0.5, 1.0);
    cv::Mat image;
    cv::warpPerspective(table, image, cv::Mat(cam), cv::Size(900, 860), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(110));

    // the markers' corners, sub-pixel: against their images under the generating homography.
    // drawMarker fills pixels x-40 … x+39, so the outer corners sit at x-40.5 and x+39.5.
    std::vector<teleskill::opencv::Marker> markers;
    CHECK(teleskill::opencv::detect_markers(image, markers) == TSK_OK);
    CHECK(markers.size() == 4);
    const cv::Point2d table_centres[4] = {{150, 150}, {650, 150}, {650, 650}, {150, 650}};
    double worst = 0.0;
    for (size_t k = 0; k < markers.size() && k < 4; ++k) {
      CHECK(markers[k].id == static_cast<int>(k));
      const cv::Point2d o = table_centres[k];
      const cv::Point2d table_corners[4] = {o + cv::Point2d(-40.5, -40.5), o + cv::Point2d(39.5, -40.5), o + cv::Point2d(39.5, 39.5),
                                            o + cv::Point2d(-40.5, 39.5)};
      for (int i = 0; i < 4; ++i) {
        const cv::Vec3d q = cam * cv::Vec3d(table_corners[i].x, table_corners[i].y, 1.0);
        const cv::Point2d truth(q[0] / q[2], q[1] / q[2]);
        worst = std::max(worst, cv::norm(markers[k].corners[i] - truth));
      }
    }
    std::printf("tilt=%.0e: worst marker corner %.3f px from the truth\n", c.tilt, worst);
    CHECK(worst < 0.5);

    teleskill::opencv::TableFrame frame;
    CHECK(teleskill::opencv::detect_table(image, 500.0, frame) == TSK_OK);
    std::vector<cv::Point2d> contour;
    CHECK(teleskill::opencv::largest_contour(image, 200.0, contour) == TSK_OK);
    tsk_shape_metrics m{};
    // rectified table coordinates: marker 0's centre at the origin, 500 px to marker 1. A marker
    // drawn into pixels x-40 … x+39 has its centre at x-0.5 (pixel centres at integers).
    const cv::Point2d centre_table(c.centre.x - 149.5, c.centre.y - 149.5);
    CHECK(teleskill::opencv::shape_metrics(frame, contour, centre_table, c.radius, m) == TSK_OK);
    std::printf("disc r=%.0f tilt=%.0e: area ratio %.4f, centre offset %.3f px, x/y %.4f\n", c.radius, c.tilt, m.area_ratio,
                m.centre_offset, m.x_over_y);
    CHECK(std::fabs(m.area_ratio - 1.0) < 0.01);
    CHECK(m.centre_offset < 1.0);
  }
  // an image without markers and an empty mask are reported, not crashed on
  teleskill::opencv::TableFrame frame;
  CHECK(teleskill::opencv::detect_table(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), 500.0, frame) == TSK_ERR_DEGENERATE);
  std::vector<cv::Point2d> contour;
  CHECK(teleskill::opencv::largest_contour(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), 128.0, contour) == TSK_ERR_DEGENERATE);
  CHECK(teleskill::opencv::detect_table(cv::Mat(), 500.0, frame) == TSK_ERR_INVALID_PARAMETER);
  std::vector<teleskill::opencv::Marker> none;
  CHECK(teleskill::opencv::detect_markers(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)), none) == TSK_OK && none.empty());
  CHECK(teleskill::opencv::detect_markers(cv::Mat(10, 10, CV_32FC1, cv::Scalar(0)), none) == TSK_ERR_INVALID_PARAMETER);
  return tsk_check_summary();
}
