// C++ wrapper test of the filter classes in teleskill.hpp: fixed-size Eigen in and out, values
// against scipy's Butterworth design, an independent direct-form-I recursion, closed-form
// responses, a synthetic F/T sensor and exact geometry; the *_or_throw set-up calls throw
// teleskill::Error with the library's status. Prints "N passed, N failed".
#include <teleskill/teleskill.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "tsk_check.h"

using teleskill::Error;
using Vector6 = Eigen::Matrix<double, 6, 1>;

static Eigen::Matrix4d pose(const Eigen::Matrix3d& r, const Eigen::Vector3d& p) {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() = r;
  t.topRightCorner<3, 1>() = p;
  return t;
}

static Eigen::Matrix3d rotation(double a, double b, double c) {
  return (Eigen::AngleAxisd(c, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Reading of a sensor (orientation o_r_s in the base) carrying `mass` at `com` (sensor frame).
static Vector6 reading(const Eigen::Matrix3d& o_r_s, double mass, const Eigen::Vector3d& com, const Vector6& bias, const Eigen::Vector3d& contact_s) {
  const Eigen::Vector3d f = o_r_s.transpose() * Eigen::Vector3d(0, 0, -9.81) * mass;
  Vector6 w;
  w << f + contact_s, com.cross(f);
  return w + bias;
}

static void test_signal() {
  // Butterworth on 3 channels: scipy butter(2, 50/500) and a direct-form-I recursion.
  auto bq = teleskill::Biquad<3>::butterworth_or_throw(1e-3, 50.0);
  Eigen::Vector3d b, a;
  CHECK(bq.coefficients(b, a) == TSK_OK);
  CHECK(std::fabs(b[0] - 0.02008336556421123) < 1e-15 && std::fabs(a[1] + 1.5610180758007182) < 1e-15 && std::fabs(a[2] - 0.6413515380575631) < 1e-15);
  Eigen::Vector3d x1 = Eigen::Vector3d::Zero(), x2 = x1, y1 = x1, y2 = x1, y;
  double worst = 0;
  for (int k = 0; k < 500; ++k) {
    const Eigen::Vector3d x(std::sin(0.03 * k), k == 0 ? 1.0 : 0.0, 2.0);
    CHECK(bq.step(x, y) == TSK_OK);
    const Eigen::Vector3d ref = b[0] * x + b[1] * x1 + b[2] * x2 - a[1] * y1 - a[2] * y2;
    x2 = x1, x1 = x, y2 = y1, y1 = ref;
    worst = std::max(worst, (y - ref).cwiseAbs().maxCoeff());
  }
  CHECK(worst < 1e-12);
  const Eigen::Vector3d kept = y;
  CHECK(bq.step(Eigen::Vector3d(0, NAN, 0), y) == TSK_ERR_NON_FINITE && y == kept);
  bool threw = false;
  try {
    teleskill::Biquad<2>::butterworth_or_throw(1e-3, 600.0);
  } catch (const Error& e) {
    threw = e.status() == TSK_ERR_FILTER_CONFIG && std::string(e.what()).find("Nyquist") != std::string::npos;
  }
  CHECK(threw);
  // A high-pass biquad from caller coefficients (scipy butter(2, 0.2, 'high')) passes no DC.
  auto hp = teleskill::Biquad<1>::from_coefficients_or_throw(Eigen::Vector3d(0.6389455251590224, -1.2778910503180447, 0.6389455251590224),
                                                            Eigen::Vector3d(1.0, -1.1429805025399011, 0.41280159809618877));
  Eigen::Matrix<double, 1, 1> one, out;
  one << 1.0;
  for (int k = 0; k < 400; ++k) hp.step(one, out);
  CHECK(std::fabs(out[0]) < 1e-12);

  auto ma = teleskill::MovingAverage<2>::create_or_throw(3);
  const double xs[5] = {1.0, 2.0, 6.0, 10.0, -2.0}, mean[5] = {1.0, 1.5, 3.0, 6.0, 14.0 / 3.0};
  Eigen::Vector2d m;
  for (int k = 0; k < 5; ++k) {
    CHECK(ma.step(Eigen::Vector2d(xs[k], -xs[k]), m) == TSK_OK);
    CHECK(std::fabs(m[0] - mean[k]) < 1e-12 && std::fabs(m[1] + mean[k]) < 1e-12);
  }
  CHECK(ma.reset() == TSK_OK && ma.step(Eigen::Vector2d(4, 4), m) == TSK_OK && m[0] == 4.0);
  threw = false;
  try {
    teleskill::MovingAverage<2>::create_or_throw(0);
  } catch (const Error& e) {
    threw = e.status() == TSK_ERR_FILTER_CONFIG;
  }
  CHECK(threw);

  // Critically damped step response in closed form.
  const double w = 15.0, dt = 1e-3;
  auto cd = teleskill::CriticallyDamped<3>::create_or_throw({dt, w, INFINITY, INFINITY}, Eigen::Vector3d::Zero());
  const Eigen::Vector3d r(0.2, -0.1, 0.05);
  Eigen::Vector3d p, v;
  worst = 0;
  for (int k = 1; k <= 400; ++k) {
    CHECK(cd.step(r, p, v) == TSK_OK);
    const double t = k * dt;
    worst = std::max(worst, (p - r * (1.0 - (1.0 + w * t) * std::exp(-w * t))).cwiseAbs().maxCoeff());
  }
  CHECK(worst < 1e-12);
  CHECK(cd.reset(Eigen::Vector3d::Ones()) == TSK_OK && cd.step(Eigen::Vector3d::Ones(), p) == TSK_OK && p == Eigen::Vector3d::Ones());

  // Jerk-limited on a Panda joint vector: limits hold, the target is reached.
  using Vector7 = Eigen::Matrix<double, 7, 1>;
  auto jl = teleskill::JerkLimited<7>::create_or_throw({dt, 10.0, 0.5, 2.0, 30.0}, Vector7::Zero());
  Vector7 target, jp, jv, ja, a0 = Vector7::Zero();
  target << 0.3, -0.5, 0.2, -1.0, 0.1, 0.8, -0.2;
  bool within = true;
  for (int k = 0; k < 6000; ++k) {
    jl.step(target, jp, jv, ja);
    within = within && ((ja - a0) / dt).cwiseAbs().maxCoeff() <= 30.0 * (1 + 1e-12) && ja.cwiseAbs().maxCoeff() <= 2.0 + 1e-12 &&
             jv.cwiseAbs().maxCoeff() <= 0.5 * 1.02;
    a0 = ja;
  }
  CHECK(within && (jp - target).cwiseAbs().maxCoeff() < 1e-3);

  // Savitzky–Golay.
  Eigen::VectorXd sw;
  CHECK(teleskill::savgol_weights(5, 2, 0, 1.0, 2.0, sw) == TSK_OK && sw.size() == 5);
  CHECK(std::fabs(sw[0] + 3.0 / 35) < 1e-14 && std::fabs(sw[2] - 17.0 / 35) < 1e-14);
  CHECK(teleskill::savgol_weights(4, 2, 0, 1.0, 2.0, sw) == TSK_ERR_FILTER_CONFIG && sw.size() == 5);
  Eigen::VectorXd xq(30), yq;
  for (int i = 0; i < 30; ++i) xq[i] = 0.5 * i * i - 3.0 * i + 1.0;
  CHECK(teleskill::savgol_filter(xq, 7, 2, 0, 1.0, yq) == TSK_OK && (yq - xq).cwiseAbs().maxCoeff() < 1e-9);
  CHECK(teleskill::savgol_filter(xq.head(5), 7, 2, 0, 1.0, yq) == TSK_ERR_SIZE_MISMATCH && yq.size() == 30);
}

static void test_force() {
  // Constant-rate F/T Kalman filter on a ramp.
  auto kc = teleskill::FtKalmanFilter::default_config();
  kc.model = TSK_FT_MODEL_CONSTANT_RATE;
  for (int i = 0; i < 6; ++i) kc.process_noise[i] = 10.0, kc.measurement_noise[i] = 0.01;
  auto kf = teleskill::FtKalmanFilter::create_or_throw(kc);
  Vector6 est, rate, slope;
  slope << 1, 2, 3, 0.1, 0.2, 0.3;
  int32_t sample = -1;
  for (int k = 1; k <= 3000; ++k) CHECK(kf.step(slope * (k * 1e-3), est, sample) == TSK_OK && sample == TSK_SAMPLE_FUSED);
  CHECK(kf.rate(rate) == TSK_OK && (rate - slope).cwiseAbs().maxCoeff() < 1e-4 && (est - 3.0 * slope).cwiseAbs().maxCoeff() < 1e-6);
  Eigen::Matrix<double, 6, 6> cov;
  CHECK(kf.covariance(cov) == TSK_OK && (cov - cov.transpose()).cwiseAbs().maxCoeff() == 0.0 && cov.diagonal().minCoeff() > 0.0);
  tsk_kalman_diagnostics d{};
  CHECK(kf.diagnostics(d) == TSK_OK && d.updated == 3000 && d.state_size == 12);
  auto kc_bad = kc;
  kc_bad.model = 9;
  bool threw = false;
  try {
    teleskill::FtKalmanFilter::create_or_throw(kc_bad);
  } catch (const Error& e) {
    threw = e.status() == TSK_ERR_INVALID_PARAMETER;
  }
  CHECK(threw);

  // Wrench pipeline with a mounted sensor and an offset EE.
  auto cfg = teleskill::WrenchPipeline::default_config();
  const Eigen::Matrix3d f_r_s = rotation(0, 0, 0.3), f_r_ee = rotation(0, 0, -M_PI / 4);
  const Eigen::Vector3d f_p_s(0, 0, 0.02), f_p_ee(0, 0, 0.1034);
  teleskill::WrenchPipeline::set_pose(cfg.flange_t_sensor, pose(f_r_s, f_p_s));
  teleskill::WrenchPipeline::set_pose(cfg.flange_t_ee, pose(f_r_ee, f_p_ee));
  const double mass = 0.7;
  const Eigen::Vector3d com_f(0.01, -0.005, 0.06);
  cfg.tool_mass = mass;
  Eigen::Map<Eigen::Vector3d>(cfg.tool_com_in_flange) = com_f;
  auto pipe = teleskill::WrenchPipeline::create_or_throw(cfg);
  const Eigen::Vector3d com_s = f_r_s.transpose() * (com_f - f_p_s);
  Vector6 bias;
  bias << 3.1, -2.4, 5.7, 0.12, -0.08, 0.05;
  auto o_r_s = [&](const Eigen::Matrix3d& o_r_ee) -> Eigen::Matrix3d { return o_r_ee * f_r_ee.transpose() * f_r_s; };
  const Eigen::Matrix3d ra = rotation(0.6, -0.4, 1.1), rb = rotation(M_PI, 0.2, 0.3);
  CHECK(pipe.tare(reading(o_r_s(ra), mass, com_s, bias, Eigen::Vector3d::Zero()), pose(ra, Eigen::Vector3d(0.4, 0, 0.5))) == TSK_OK);
  Vector6 got;
  CHECK(pipe.bias(got) == TSK_OK && (got - bias).cwiseAbs().maxCoeff() < 1e-12);
  // 10 N into the surface (base −z) at the sensor origin.
  const Eigen::Vector3d contact_base(0, 0, -10);
  const Eigen::Vector3d contact_s = o_r_s(rb).transpose() * contact_base;
  const Eigen::Matrix4d o_t_ee = pose(rb, Eigen::Vector3d(0.5, 0.1, 0.2));
  tsk_wrench_output out{};
  for (int k = 0; k < 1500; ++k) CHECK(pipe.step(reading(o_r_s(rb), mass, com_s, bias, contact_s), o_t_ee, out) == TSK_OK);
  const Eigen::Vector3d f_ee = rb.transpose() * contact_base;
  const Eigen::Vector3d lever_ee = f_r_ee.transpose() * (f_p_s - f_p_ee);
  Vector6 expect_ee, expect_base;
  expect_ee << f_ee, lever_ee.cross(f_ee);
  expect_base << contact_base, rb * lever_ee.cross(f_ee);
  CHECK((teleskill::WrenchView::in_ee(out) - expect_ee).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((teleskill::WrenchView::in_base(out) - expect_base).cwiseAbs().maxCoeff() < 1e-6);
  const double tr_base = teleskill::WrenchView::cov_base(out).topLeftCorner<3, 3>().trace();
  CHECK(std::fabs(tr_base - teleskill::WrenchView::cov_sensor(out).topLeftCorner<3, 3>().trace()) < 1e-15);
  // The transposed (row-major) pose is refused and the output kept.
  const tsk_wrench_output before = out;
  CHECK(pipe.step(reading(o_r_s(rb), mass, com_s, bias, contact_s), Eigen::Matrix4d(o_t_ee.transpose()), out) == TSK_ERR_NOT_A_TRANSFORM);
  CHECK(std::memcmp(&before, &out, sizeof out) == 0);
  CHECK(pipe.diagnostics(d) == TSK_OK && d.updated == 1500);
  auto cfg_bad = cfg;
  cfg_bad.flange_t_ee[3] = 0.1;
  threw = false;
  try {
    teleskill::WrenchPipeline::create_or_throw(cfg_bad);
  } catch (const Error& e) {
    threw = e.status() == TSK_ERR_NOT_A_TRANSFORM && std::string(e.what()).find("flange_t_ee") != std::string::npos;
  }
  CHECK(threw);

  // O_F_ext_hat_K front-end.
  auto franka = teleskill::FrankaWrenchFilter::create_or_throw(teleskill::FtKalmanFilter::default_config());
  Vector6 offset, contact;
  offset << 1.2, -0.7, 2.5, 0.1, 0.0, -0.2;
  contact << 0, 0, -10, 0, 0, 0;
  CHECK(franka.tare(offset) == TSK_OK);
  const Eigen::Matrix4d flipped = pose(rotation(M_PI, 0, 0), Eigen::Vector3d(0.4, 0, 0.3));
  for (int k = 0; k < 2000; ++k) franka.step(offset + contact, flipped, out);
  CHECK((teleskill::WrenchView::in_base(out) - contact).cwiseAbs().maxCoeff() < 1e-3 && std::fabs(out.in_ee[2] - 10.0) < 1e-3);

  // Tool identification from 10 static poses recovers the tool of the pipeline above.
  Eigen::Matrix<double, 6, Eigen::Dynamic> raw(6, 10);
  std::vector<Eigen::Matrix4d> poses;
  for (int k = 0; k < 10; ++k) {
    const Eigen::Matrix3d r = rotation(0.5 * k, 0.9 * std::sin(1.3 * k), 0.7 * k);
    raw.col(k) = reading(o_r_s(r), mass, com_s, bias, Eigen::Vector3d::Zero());
    poses.push_back(pose(r, Eigen::Vector3d(0.3, 0.0, 0.4)));
  }
  tsk_identified_tool id{};
  CHECK(teleskill::identify_tool(&cfg, raw, poses, id) == TSK_OK);
  CHECK(std::fabs(id.mass - mass) < 1e-9 && (Eigen::Map<const Eigen::Vector3d>(id.com_in_flange) - com_f).cwiseAbs().maxCoeff() < 1e-9);
  CHECK((Eigen::Map<const Vector6>(id.bias) - bias).cwiseAbs().maxCoeff() < 1e-9);
  poses.pop_back();
  CHECK(teleskill::identify_tool(&cfg, raw, poses, id) == TSK_ERR_SIZE_MISMATCH);
}

static void test_metrics() {
  Eigen::Matrix<double, 2, 4> markers;
  markers << 102.0, 88.0, 640.0, 600.0, 95.0, 610.0, 580.0, 120.0;
  auto tm = teleskill::TableMapping::create_or_throw(markers);
  Eigen::Vector2d t;
  CHECK(tm.map(markers.col(2), t) == TSK_OK && (t - Eigen::Vector2d(0.125, 0.125)).cwiseAbs().maxCoeff() < 1e-12);
  const Eigen::Vector3d h = tm.homography() * Eigen::Vector3d(markers(0, 1), markers(1, 1), 1.0);
  CHECK(std::fabs(h[0] / h[2]) < 1e-9 && std::fabs(h[1] / h[2] - 500.0) < 1e-9 && tm.metres_per_px() == 0.125 / 500.0);
  Eigen::Matrix<double, 2, 4> collinear;
  collinear << 0, 1, 2, 0, 0, 1, 2, 1;
  teleskill::TableMapping bad;
  CHECK(teleskill::TableMapping::create(collinear, 500.0, 0.125, bad) == TSK_ERR_DEGENERATE);

  Eigen::Matrix<double, 2, Eigen::Dynamic> rect(2, 4);
  rect << 1, 5, 5, 1, 1, 1, 3, 3;
  tsk_region_properties rp{};
  CHECK(teleskill::contour_properties(rect, rp) == TSK_OK && std::fabs(rp.area - 8.0) < 1e-12 && std::fabs(rp.centroid[0] - 3.0) < 1e-12);
  Eigen::Matrix<double, 6, 1> ratings, weights;
  ratings << 12, 6, 9, 3, 15, 0;
  weights << 5, 1, 3, 2, 4, 0;
  double v = 0;
  CHECK(teleskill::tlx_raw(ratings, TSK_THESIS_TLX_SCALE_MAX, v) == TSK_OK && v == 7.5);
  CHECK(teleskill::tlx_weighted(ratings, weights, TSK_THESIS_TLX_SCALE_MAX, v) == TSK_OK && std::fabs(v - 10.6) < 1e-12);
  Eigen::VectorXd force(4);
  force << 9.5, 10.5, 10.0, 12.0;
  const double desired = 10.0;
  tsk_force_statistics fs{};
  CHECK(teleskill::force_statistics(force, &desired, fs) == TSK_OK && fs.mean == 10.5 && std::fabs(fs.variance - 7.0 / 6.0) < 1e-12 &&
        std::fabs(fs.mean_abs_error - 0.75) < 1e-15);
  Eigen::VectorXd heights(3);
  heights << 3.0, 3.3, 2.7;
  tsk_thickness_statistics ts{};
  CHECK(teleskill::thickness_statistics(heights, ts) == TSK_OK && std::fabs(ts.mean - 3.0) < 1e-12 && std::fabs(ts.variance - 0.09) < 1e-12);
  CHECK(teleskill::thickness_statistics(heights.head(1), ts) == TSK_ERR_SIZE_MISMATCH);
}

int main() {
  test_signal();
  test_force();
  test_metrics();
  return tsk_check_summary();
}
