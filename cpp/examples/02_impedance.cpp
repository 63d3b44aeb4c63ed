// 02_impedance (C++): built-in Panda in the built-in simulator, Cartesian impedance tracking a
// 10 cm minimum-jerk move along x over 2 s — same scenario as 02_impedance.c/.py/.rs.
#include <teleskill/teleskill.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

int main() {
  try {
    auto model = teleskill::Model::panda_or_throw();
    auto ctrl = teleskill::Controller::create_or_throw(model);
    Eigen::Matrix<double, 7, 1> q0;
    q0 << 0.0, -M_PI / 4, 0.0, -3 * M_PI / 4, 0.0, M_PI / 2, M_PI / 4;
    auto sim = teleskill::Simulator::create_or_throw(model, q0);
    tsk_control_input in{};
    tsk_control_output out{};
    sim.state(in);
    in.target_orientation[0] = 1.0;
    ctrl.step(in, out);  // first step at rest: read the start pose
    const Eigen::Vector3d start(out.position[0], out.position[1], out.position[2]);
    double quat[4];
    std::memcpy(quat, out.orientation, sizeof quat);
    double worst = 0.0;
    for (int k = 0; k < 3000; ++k) {
      sim.state(in);
      const double s = std::clamp(in.time / 2.0, 0.0, 1.0);
      Eigen::Map<Eigen::Vector3d>(in.target_position) = start + Eigen::Vector3d(0.10 * s * s * s * (10 - 15 * s + 6 * s * s), 0, 0);
      std::memcpy(in.target_orientation, quat, sizeof quat);
      in.target_time = in.time;
      if (ctrl.step(in, out) != TSK_OK || out.status != 0) return 1;
      if (k > 2500) worst = std::max(worst, std::fabs(out.pose_error[0]));
      sim.step(Eigen::Map<const Eigen::Matrix<double, 7, 1>>(out.tau));
    }
    std::printf("moved %.4f m along x; settled |error| %.2e m\n", out.position[0] - start[0], worst);
    return worst < 2e-3 ? 0 : 1;
  } catch (const teleskill::Error& e) {
    std::fprintf(stderr, "teleskill: %s\n", e.what());
    return 1;
  }
}
