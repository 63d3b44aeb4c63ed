// The libfranka adapter: franka::Robot::control's torque callback around the teleskill loop
// core (tsk_robot_*). It only converts types; start-up, modes, limits, stops and recovery are
// decided by the loop core. Thin on purpose: CI cannot build this file (no registry ships
// libfranka's headers), it tests the core instead.
#pragma once

#include <franka/robot.h>
#include <franka/robot_state.h>
#include <teleskill/teleskill.h>

#include <functional>
#include <string>

namespace teleskill {
namespace franka_adapter {

// Copies a franka::RobotState into the loop core's state (same fields, same layouts).
void copy_state(const franka::RobotState& in, tsk_robot_state* out);

// Collision thresholds the app sets before torque control [N·m ×7, N / N·m ×6]: high enough
// that a compliant controller's own contact handling (the safety layer's force limit and
// compliant stop) acts first; the reflex remains as the last line.
struct CollisionThresholds {
  std::array<double, 7> torque_lower{{20, 20, 18, 18, 16, 14, 12}};
  std::array<double, 7> torque_upper{{40, 40, 36, 36, 32, 28, 24}};
  std::array<double, 6> force_lower{{20, 20, 20, 25, 25, 25}};
  std::array<double, 6> force_upper{{40, 40, 40, 50, 50, 50}};
};

// Called every cycle before the core steps, with the state and the robot time [s] since the session started; it may
// send mode commands (allocation-free tsk_robot_set_*), never block.
using CycleHook = std::function<void(tsk_robot* core, const tsk_robot_state& state, double t)>;

struct SessionResult {
  bool completed = false;    // the session ran to its end
  bool robot_error = false;  // a franka::ControlException ended it
  bool recovered = false;    // automaticErrorRecovery succeeded and the core was re-seeded
  std::string message;       // what libfranka said
  int phase = TSK_ROBOT_IDLE;
  long cycles = 0;                            // callbacks run
  double max_torque_step = 0.0;               // largest |Δτ| between two commands [N·m]
  std::array<double, 3> final_position{};     // controlled frame at the end [m]
  std::array<double, 3> final_reference{};    // the reference it followed [m]
};

// Runs one torque-control session of `duration` seconds on `robot` with the loop core `core`
// (borrowed): the first callback state starts the core (rate limiter seeded from tau_J_d);
// the session ends after `duration` or once a compliant stop has ramped to zero. A
// franka::ControlException becomes tsk_robot_report_error (and, with `recover`,
// Robot::automaticErrorRecovery + tsk_robot_recover on a fresh state).
// `after`, when set, is called every cycle after the core stepped, with the state and the output (e.g. to queue the
// cycle's LCM messages with the allocation-free tsk_lcm_robot_publisher_push); it must not block.
using AfterStep = std::function<void(const tsk_robot_state& state, const tsk_robot_output& out)>;
SessionResult run_session(franka::Robot& robot, tsk_robot* core, double duration, const CycleHook& hook, bool recover,
                          const AfterStep& after = {});

}  // namespace franka_adapter
}  // namespace teleskill
