// 02_impedance (C++): built-in Panda in the built-in simulator, Cartesian impedance tracking a
// 10 cm minimum-jerk move along x over 2 s — same scenario as 02_impedance.c/.py/.rs.
#include <teleskill/teleskill.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

int main() {
  auto model = teleskill::Model::panda_or_throw();
  tsk_controller* ctrl = nullptr;
  tsk_simulator* sim = nullptr;
  const double q0[7] = {0.0, -M_PI / 4, 0.0, -3 * M_PI / 4, 0.0, M_PI / 2, M_PI / 4};
  teleskill::check(tsk_controller_new_panda(model.get(), &ctrl));
  teleskill::check(tsk_simulator_new(model.get(), q0, 7, std::nan(""), &sim));
  tsk_control_input in{};
  tsk_control_output out{};
  tsk_simulator_state(sim, in.q, in.dq, &in.time, in.wrench_ext);
  in.target_orientation[0] = 1.0;
  tsk_controller_step(ctrl, &in, &out);
  Eigen::Vector3d start(out.position[0], out.position[1], out.position[2]);
  double quat[4];
  std::memcpy(quat, out.orientation, sizeof quat);
  double worst = 0.0;
  for (int k = 0; k < 3000; ++k) {
    tsk_simulator_state(sim, in.q, in.dq, &in.time, in.wrench_ext);
    const double s = std::clamp(in.time / 2.0, 0.0, 1.0);
    Eigen::Map<Eigen::Vector3d> target(in.target_position);
    target = start + Eigen::Vector3d(0.10 * s * s * s * (10 - 15 * s + 6 * s * s), 0, 0);
    std::memcpy(in.target_orientation, quat, sizeof quat);
    in.target_time = in.time;
    if (tsk_controller_step(ctrl, &in, &out) != TSK_OK || out.status != 0) return 1;
    if (k > 2500) worst = std::max(worst, std::fabs(out.pose_error[0]));
    tsk_simulator_step(sim, out.tau, 7);
  }
  std::printf("moved %.4f m along x; settled |error| %.2e m\n", out.position[0] - start[0], worst);
  tsk_simulator_free(sim);
  tsk_controller_free(ctrl);
  return worst < 2e-3 ? 0 : 1;
}
