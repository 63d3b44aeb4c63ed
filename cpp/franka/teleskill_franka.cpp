#include "teleskill_franka.hpp"

#include <franka/exception.h>

#include <array>
#include <cmath>
#include <cstdio>

namespace teleskill {
namespace franka_adapter {

void copy_state(const franka::RobotState& in, tsk_robot_state* out) {
  out->time = in.time.toSec();
  for (int i = 0; i < 7; ++i) {
    out->q[i] = in.q[i];
    out->dq[i] = in.dq[i];
    out->tau_J[i] = in.tau_J[i];
    out->tau_J_d[i] = in.tau_J_d[i];
  }
  for (int i = 0; i < 16; ++i) out->O_T_EE[i] = in.O_T_EE[i];
  for (int i = 0; i < 6; ++i) out->O_F_ext_hat_K[i] = in.O_F_ext_hat_K[i];
}

SessionResult run_session(franka::Robot& robot, tsk_robot* core, double duration, const CycleHook& hook, bool recover,
                          const AfterStep& after) {
  SessionResult result;
  // everything the callback touches exists before control() starts: no allocation inside it
  tsk_robot_state state{};
  tsk_robot_output out{};
  std::array<double, 7> tau{};
  bool first = true;
  double t0 = 0.0;
  auto callback = [&](const franka::RobotState& s, franka::Duration) -> franka::Torques {
    copy_state(s, &state);
    if (first) {
      first = false;
      t0 = state.time;
      tsk_robot_shutdown(core);
      tsk_robot_start(core, &state);  // seeds the rate limiter from tau_J_d, holds the pose
    }
    const double t = state.time - t0;
    if (hook) hook(core, state, t);
    tsk_robot_step(core, &state, &out);  // never fails on a valid handle; the torque is always safe
    if (after) after(state, out);
    for (int i = 0; i < 7; ++i) {
      const double step = std::fabs(out.tau[i] - (result.cycles == 0 ? state.tau_J_d[i] : tau[i]));
      result.max_torque_step = std::fmax(result.max_torque_step, step);
      tau[i] = out.tau[i];
    }
    ++result.cycles;
    franka::Torques cmd(tau);
    const bool stopped = out.phase == TSK_ROBOT_COMPLIANT_STOP && out.ramp <= 0.0;
    if (t >= duration || stopped || out.phase == TSK_ROBOT_ERROR) return franka::MotionFinished(cmd);
    return cmd;
  };
  try {
    // torque rate limiting stays in the loop core (one place): libfranka's own is off
    robot.control(callback, /*limit_rate=*/false);
    result.completed = true;
  } catch (const franka::ControlException& e) {
    tsk_robot_report_error(core);
    result.robot_error = true;
    result.message = e.what();
    std::fprintf(stderr, "teleskill-franka: control exception: %s (%zu log records)\n", e.what(), e.log.size());
    if (recover) {
      try {
        robot.automaticErrorRecovery();
        franka::RobotState s = robot.readOnce();
        copy_state(s, &state);
        result.recovered = tsk_robot_recover(core, &state) == TSK_OK;
      } catch (const franka::Exception& e2) {
        result.message += std::string("; recovery failed: ") + e2.what();
      }
    }
  }
  result.phase = out.phase;
  for (int i = 0; i < 3; ++i) {
    result.final_position[i] = out.position[i];
    result.final_reference[i] = out.reference_position[i];
  }
  return result;
}

}  // namespace franka_adapter
}  // namespace teleskill
