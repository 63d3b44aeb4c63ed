// C++ wrapper test, robot loop core (teleskill::RobotLoop over tsk_robot_*), on the built-in
// simulator (which adds gravity itself, like a Franka):
// - state conversion: O_T_EE is read column-major (libfranka's layout, Eigen's too) — a
//   row-major matrix is refused; the controlled frame is the flange or libfranka's F_T_EE, both
//   checked against the Panda's DH parameters at q = 0 (Franka's documentation);
// - start-up without a jump: the first command is rate-limited from tau_J_d, never from tau_J;
// - every mode transition, and every refused one;
// - a NaN state and a stale state (repeated clock, clock gap) → compliant stop with a ramp;
// - a 15 ms driver stall is survived: no torque or reference jump on resume;
// - the same torques as tsk_controller_step on the same input (bit for bit while holding, to
//   rounding while the bridge moves the target).
#include <teleskill/teleskill.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "tsk_check.h"

using teleskill::Controller;
using teleskill::Model;
using teleskill::RobotLoop;
using teleskill::Simulator;
using teleskill::TargetBridge;
using Vector4 = Eigen::Matrix<double, 4, 1>;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Vector7 = Eigen::Matrix<double, 7, 1>;

static const Vector7 kReady = (Vector7() << 0.0, -M_PI / 4, 0.0, -3 * M_PI / 4, 0.0, M_PI / 2, M_PI / 4).finished();
static const double kRate = 0.9;  // default safety.tau_rate_max [N·m per 1 ms cycle]

// The simulator's state as libfranka would send it (O_T_EE = the flange, column-major).
static tsk_robot_state state_of(const Simulator& sim, const Vector7& tau_J_d = Vector7::Zero()) {
  tsk_control_input in{};
  sim.state(in);
  Eigen::Matrix4d t;
  sim.tip_pose(t);
  return teleskill::robot_state(in.time, Eigen::Map<const Vector7>(in.q), Eigen::Map<const Vector7>(in.dq), tau_J_d, t);
}

static Vector4 wxyz(const Eigen::Matrix3d& r) {
  const Eigen::Quaterniond q(r);
  return Vector4(q.w(), q.x(), q.y(), q.z());
}

static void state_conversion_and_frames() {
  Model model = Model::panda_or_throw();
  // Panda DH (Franka docs, "Robot and interface specifications"): d1 0.333, d3 0.316, a4 0.0825,
  // a5 −0.0825, d5 0.384, a7 0.088, d_F 0.107. At q = 0 the flange sits at (0.088, 0, 0.926) with
  // R = diag(1, −1, −1).
  const Eigen::Vector3d flange0(0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107);
  RobotLoop flange = RobotLoop::create_or_throw(model);
  Eigen::Matrix4d t;
  CHECK(flange.controlled_pose(Vector7::Zero(), t) == TSK_OK);
  std::printf("flange at q=0: (%.6f, %.6f, %.6f), expected (0.088, 0, 0.926)\n", t(0, 3), t(1, 3), t(2, 3));
  CHECK((t.block<3, 1>(0, 3) - flange0).norm() < 1e-9);
  CHECK((t.block<3, 3>(0, 0) - Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()).norm() < 1e-9);
  CHECK(t.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1)));

  // libfranka's F_T_EE for the Franka Hand: 0.1034 m along the flange z, rotated −π/4 about z
  Eigen::Matrix4d f_t_ee = Eigen::Matrix4d::Identity();
  f_t_ee.block<3, 3>(0, 0) = Eigen::AngleAxisd(-M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  f_t_ee(2, 3) = 0.1034;
  tsk_robot_options opt = teleskill::robot_options_default();
  opt.use_F_T_EE = 1;
  std::copy(f_t_ee.data(), f_t_ee.data() + 16, opt.F_T_EE);  // column-major, as libfranka sends it
  RobotLoop tcp = RobotLoop::create_or_throw(model, opt);
  Eigen::Matrix4d e;
  CHECK(tcp.controlled_pose(Vector7::Zero(), e) == TSK_OK);
  const Eigen::Matrix4d expected = t * f_t_ee;
  std::printf("TCP at q=0: (%.6f, %.6f, %.6f), expected (%.6f, %.6f, %.6f)\n", e(0, 3), e(1, 3), e(2, 3), expected(0, 3), expected(1, 3),
              expected(2, 3));
  CHECK((e - expected).cwiseAbs().maxCoeff() < 1e-9);
  CHECK(std::abs(e(2, 3) - (flange0.z() - 0.1034)) < 1e-9);  // the flange's z axis points down at q = 0

  // a row-major F_T_EE (translation in the last row) is refused at construction
  Eigen::Matrix4d transposed = f_t_ee.transpose();
  std::copy(transposed.data(), transposed.data() + 16, opt.F_T_EE);
  RobotLoop bad;
  CHECK(RobotLoop::create(model, nullptr, opt, bad) == TSK_ERR_NOT_A_TRANSFORM);

  // start: O_T_EE column-major matches the model (mismatch ≈ 0); the same matrix row-major is
  // not a transform (mismatch NaN) and the core still starts from q
  Simulator sim = Simulator::create_or_throw(model, kReady);
  tsk_robot_state s = state_of(sim);
  double mismatch = -1.0;
  CHECK(flange.start(s) == TSK_OK && flange.start_frame_mismatch(mismatch) == TSK_OK);
  std::printf("start frame mismatch (column-major O_T_EE): %.3e m\n", mismatch);
  CHECK(mismatch < 1e-9);
  CHECK(flange.shutdown() == TSK_OK);
  Eigen::Matrix4d row_major = Eigen::Map<const Eigen::Matrix4d>(s.O_T_EE).transpose();
  std::copy(row_major.data(), row_major.data() + 16, s.O_T_EE);
  CHECK(flange.start(s) == TSK_OK && flange.start_frame_mismatch(mismatch) == TSK_OK);
  CHECK(std::isnan(mismatch));
}

static void start_up_without_a_jump() {
  Model model = Model::panda_or_throw();
  Simulator sim = Simulator::create_or_throw(model, kReady);
  RobotLoop core = RobotLoop::create_or_throw(model);
  // the robot applies a command of its own at hand-over (tau_J_d); the measured tau_J carries
  // gravity (≈ −30 N·m on joint 2 at this pose); seeding from tau_J would jump by that much
  const Vector7 tau_J_d = (Vector7() << 1.5, -2.0, 0.8, 1.2, -0.5, 0.3, 0.1).finished();
  tsk_robot_state s = state_of(sim, tau_J_d);
  s.tau_J[1] = -30.0;
  tsk_robot_output out{};
  CHECK(core.step(s, out) == TSK_OK && out.phase == TSK_ROBOT_IDLE && RobotLoop::torque(out).isZero());  // idle: zero, nothing changes
  CHECK(core.start(s) == TSK_OK);
  Vector7 last = tau_J_d;
  double max_step = 0.0, max_drift = 0.0;
  Eigen::Matrix4d t0;
  sim.tip_pose(t0);
  bool ok = true;
  for (int k = 0; k < 1000; ++k) {
    tsk_robot_state st = state_of(sim, last);
    ok &= core.step(st, out) == TSK_OK && out.phase == TSK_ROBOT_RUNNING && out.mode == TSK_ROBOT_MODE_HOLD;
    max_step = std::fmax(max_step, (RobotLoop::torque(out) - last).cwiseAbs().maxCoeff());
    last = RobotLoop::torque(out);
    ok &= sim.step(last) == TSK_OK;
    Eigen::Matrix4d t;
    sim.tip_pose(t);
    max_drift = std::fmax(max_drift, (t.block<3, 1>(0, 3) - t0.block<3, 1>(0, 3)).norm());
  }
  std::printf("start-up: largest command step %.4f N·m (limit %.1f), hold drift %.3e m over 1 s\n", max_step, kRate, max_drift);
  CHECK(ok);
  CHECK(max_step <= kRate + 1e-12);
  CHECK(max_drift < 1e-3);
}

static void every_mode_transition() {
  Model model = Model::panda_or_throw();
  Simulator sim = Simulator::create_or_throw(model, kReady);
  RobotLoop core = RobotLoop::create_or_throw(model);
  tsk_robot_output out{};
  Vector7 last = Vector7::Zero();
  auto cycle = [&](int n) {
    for (int i = 0; i < n; ++i) {
      core.step(state_of(sim, last), out);
      last = RobotLoop::torque(out);
      sim.step(last);
    }
  };
  Eigen::Matrix4d t;
  sim.tip_pose(t);
  const Eigen::Vector3d p0 = t.block<3, 1>(0, 3);
  const Vector4 o0 = wxyz(t.block<3, 3>(0, 0));

  // idle refuses modes; start → running / hold
  CHECK(core.set_hold() == TSK_ERR_ROBOT_PHASE);
  CHECK(core.set_impedance_target(p0, o0) == TSK_ERR_ROBOT_PHASE);
  CHECK(core.start(state_of(sim)) == TSK_OK);
  CHECK(core.start(state_of(sim)) == TSK_ERR_ROBOT_PHASE);  // already running
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_RUNNING && out.mode == TSK_ROBOT_MODE_HOLD);
  // running: impedance → hybrid → follower → skill → hold
  CHECK(core.set_impedance_target(p0 + Eigen::Vector3d(0.01, 0, 0), o0) == TSK_OK);
  cycle(1);
  CHECK(out.mode == TSK_ROBOT_MODE_IMPEDANCE && out.phase == TSK_ROBOT_RUNNING);
  CHECK(core.set_hybrid(p0, o0, Vector6::Zero()) == TSK_OK);
  cycle(1);
  CHECK(out.mode == TSK_ROBOT_MODE_HYBRID);
  CHECK(core.set_follow_target(p0, o0, state_of(sim).time) == TSK_OK);
  cycle(1);
  CHECK(out.mode == TSK_ROBOT_MODE_FOLLOW);
  CHECK(core.play_skill() == TSK_ERR_ROBOT_NO_SKILL);  // nothing loaded
  teleskill::DemoMatrix demo(501, 8);
  for (int i = 0; i < 501; ++i) {
    const double s = i / 500.0, mj = 10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5);
    demo.row(i) << 0.5 * s, 0.3, 0.05 * mj, 0.5, 1.0, 0.0, 0.0, 0.0;
  }
  teleskill::Skill skill = teleskill::fit_skill_or_throw(demo);
  CHECK(core.load_skill(skill) == TSK_OK);
  CHECK(core.set_skill(p0 + Eigen::Vector3d(0, 0.02, 0), o0) == TSK_OK);
  cycle(1);
  CHECK(out.mode == TSK_ROBOT_MODE_SKILL && out.skill_time > 0.0);
  CHECK(core.set_hold() == TSK_OK);
  cycle(1);
  CHECK(out.mode == TSK_ROBOT_MODE_HOLD);
  // running → compliant stop (latched: modes refused) → recovered → running
  CHECK(core.request_stop() == TSK_OK);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_COMPLIANT_STOP && out.stop_reason == 1);
  CHECK(core.set_hold() == TSK_ERR_ROBOT_PHASE);
  CHECK(core.start(state_of(sim)) == TSK_ERR_ROBOT_PHASE);
  cycle(600);
  CHECK(out.phase == TSK_ROBOT_COMPLIANT_STOP && out.ramp == 0.0);
  CHECK(core.recover(state_of(sim, last)) == TSK_OK);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_RECOVERED && out.mode == TSK_ROBOT_MODE_HOLD && out.stop_reason == 0);
  CHECK(core.set_impedance_target(p0, o0) == TSK_OK);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_RUNNING && out.mode == TSK_ROBOT_MODE_IMPEDANCE);
  // running → error (driver-reported) → recovered; recovered → compliant stop; → idle
  CHECK(core.report_error() == TSK_OK);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_ERROR && out.stop_reason == 6);
  CHECK(core.set_hold() == TSK_ERR_ROBOT_PHASE);
  CHECK(core.recover(state_of(sim, last)) == TSK_OK);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_RECOVERED);
  CHECK(core.request_stop() == TSK_OK);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_COMPLIANT_STOP);
  CHECK(core.shutdown() == TSK_OK);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_IDLE && RobotLoop::torque(out).isZero());
  CHECK(core.recover(state_of(sim)) == TSK_ERR_ROBOT_PHASE);  // nothing to recover from when idle
  // a non-finite target is refused and changes nothing
  CHECK(core.start(state_of(sim, last)) == TSK_OK);
  CHECK(core.set_impedance_target(Eigen::Vector3d(NAN, 0, 0), o0) == TSK_ERR_INVALID_PARAMETER);
  CHECK(core.set_impedance_target(p0, Vector4(2.0, 0, 0, 0)) == TSK_ERR_INVALID_PARAMETER);
  cycle(1);
  CHECK(out.phase == TSK_ROBOT_RUNNING && out.mode == TSK_ROBOT_MODE_HOLD);
}

// Moving at `speed` along x, then one bad state: a compliant stop that ramps down without a jump.
static void bad_state_stops(const char* what, int expect_reason, void (*spoil)(tsk_robot_state&, const tsk_robot_state&, int), int bad_cycles) {
  Model model = Model::panda_or_throw();
  Simulator sim = Simulator::create_or_throw(model, kReady);
  RobotLoop core = RobotLoop::create_or_throw(model);
  tsk_robot_output out{};
  Vector7 last = Vector7::Zero();
  CHECK(core.start(state_of(sim)) == TSK_OK);
  Eigen::Matrix4d t;
  sim.tip_pose(t);
  CHECK(core.set_impedance_target(t.block<3, 1>(0, 3) + Eigen::Vector3d(0.1, 0, 0), wxyz(t.block<3, 3>(0, 0))) == TSK_OK);
  tsk_robot_state good{};
  for (int k = 0; k < 400; ++k) {
    good = state_of(sim, last);
    core.step(good, out);
    last = RobotLoop::torque(out);
    sim.step(last);
  }
  CHECK(out.phase == TSK_ROBOT_RUNNING);
  double max_step = 0.0, last_ramp = 1.0;
  bool finite = true, ramp_monotone = true;
  int phase_at_bad = -1, reason = -1;
  for (int k = 0; k < 700; ++k) {
    tsk_robot_state s = state_of(sim, last);
    if (k < bad_cycles) spoil(s, good, k);
    core.step(s, out);
    if (k == bad_cycles - 1) {
      phase_at_bad = out.phase;
      reason = out.stop_reason;
    }
    const Vector7 tau = RobotLoop::torque(out);
    finite &= tau.allFinite();
    max_step = std::fmax(max_step, (tau - last).cwiseAbs().maxCoeff());
    ramp_monotone &= out.ramp <= last_ramp;
    last_ramp = out.ramp;
    last = tau;
    sim.step(last);
  }
  std::printf("%s: phase %d, stop reason %d, largest command step %.4f N·m, final ramp %.2f\n", what, phase_at_bad, reason, max_step, out.ramp);
  CHECK(phase_at_bad == TSK_ROBOT_COMPLIANT_STOP && reason == expect_reason);
  CHECK(out.phase == TSK_ROBOT_COMPLIANT_STOP && out.ramp == 0.0 && ramp_monotone);
  CHECK(finite && max_step <= kRate + 1e-12);
}

static void nan_state_stops() {
  bad_state_stops("NaN q", 2, [](tsk_robot_state& s, const tsk_robot_state&, int) { s.q[3] = std::numeric_limits<double>::quiet_NaN(); }, 1);
  bad_state_stops("NaN dq", 2, [](tsk_robot_state& s, const tsk_robot_state&, int) { s.dq[0] = std::numeric_limits<double>::quiet_NaN(); }, 1);
}

static void stale_state_stops() {
  // the same sample 20 times (the robot clock stopped): the first 19 repeat the command
  bad_state_stops("repeated clock", 3, [](tsk_robot_state& s, const tsk_robot_state& good, int) { s = good; }, 20);
  // a 0.2 s gap in the robot clock (> max_state_gap 0.1 s)
  bad_state_stops("clock gap", 3, [](tsk_robot_state& s, const tsk_robot_state&, int) { s.time += 0.2; }, 1);
}

// A 15 ms stall of the driver mid-motion: the robot re-applies the last torque for 15 cycles
// (the FCI's rule for a lost controller packet), then the core sees the clock jump by 16 ms.
// Documented policy (cpp/franka/README.md): a gap under max_state_gap is no stale state; the
// rate limiter compares with the last command (what the robot applied), so the first command
// after the stall moves ≤ 0.9 N·m; the bridge advances one period per cycle, not by the gap,
// so the reference does not jump.
static void stall_is_survived_without_a_jump() {
  Model model = Model::panda_or_throw();
  Simulator sim = Simulator::create_or_throw(model, kReady);
  RobotLoop core = RobotLoop::create_or_throw(model);
  tsk_robot_output out{};
  Vector7 last = Vector7::Zero();
  CHECK(core.start(state_of(sim)) == TSK_OK);
  Eigen::Matrix4d t;
  sim.tip_pose(t);
  const Eigen::Vector3d goal = t.block<3, 1>(0, 3) + Eigen::Vector3d(0.0, 0.08, 0.0);
  CHECK(core.set_impedance_target(goal, wxyz(t.block<3, 3>(0, 0))) == TSK_OK);
  Eigen::Vector3d ref_prev = Eigen::Vector3d::Zero();
  double ref_step_before = 0.0, ref_step_resume = 0.0, tau_step_resume = 0.0, max_step = 0.0;
  bool running = true;
  for (int k = 0; k < 3000; ++k) {
    if (k == 400) {
      for (int i = 0; i < 15; ++i) sim.step(last);  // the stall: no command, the robot holds the last torque
    }
    core.step(state_of(sim, last), out);
    const Eigen::Vector3d ref = Eigen::Map<const Eigen::Vector3d>(out.reference_position);
    const double step = (RobotLoop::torque(out) - last).cwiseAbs().maxCoeff();
    max_step = std::fmax(max_step, step);
    if (k == 399) ref_step_before = (ref - ref_prev).norm();
    if (k == 400) {
      ref_step_resume = (ref - ref_prev).norm();
      tau_step_resume = step;
    }
    running &= out.phase == TSK_ROBOT_RUNNING;
    ref_prev = ref;
    last = RobotLoop::torque(out);
    sim.step(last);
  }
  sim.tip_pose(t);
  std::printf("15 ms stall: reference step before %.4f mm, on resume %.4f mm; command step on resume %.4f N·m (largest %.4f); final error %.3f mm\n",
              ref_step_before * 1e3, ref_step_resume * 1e3, tau_step_resume, max_step, (t.block<3, 1>(0, 3) - goal).norm() * 1e3);
  CHECK(running);
  CHECK(ref_step_before > 0.0 && ref_step_resume <= 1.05 * ref_step_before);
  CHECK(max_step <= kRate + 1e-12);
  CHECK((t.block<3, 1>(0, 3) - goal).norm() < 1e-3);
}

static void identical_to_the_plain_controller() {
  Model model = Model::panda_or_throw();
  Simulator sim = Simulator::create_or_throw(model, kReady);
  RobotLoop core = RobotLoop::create_or_throw(model);
  // the plain controller as the core configures it: Franka gravity convention, posture at start
  tsk_controller_config cfg = teleskill::default_controller_config_or_throw(model);
  cfg.gravity_compensation = 0;
  Controller plain = Controller::create_or_throw(model, cfg);
  CHECK(core.start(state_of(sim)) == TSK_OK);
  tsk_control_input in{};
  std::copy(kReady.data(), kReady.data() + 7, in.posture);
  in.use_posture = 1;
  in.mode = TSK_MODE_IMPEDANCE;
  tsk_control_output pout{};
  tsk_robot_output out{};
  TargetBridge bridge;
  tsk_reference ref{};
  Eigen::Vector3d goal;
  Vector4 goal_o;
  long differing = 0, differing_in_hold = 0, status_differing = 0, first_differing = -1;
  double max_difference = 0.0;
  for (int k = 0; k < 1500; ++k) {
    const tsk_robot_state s = state_of(sim);
    if (k == 300) {
      Eigen::Matrix4d t;
      sim.tip_pose(t);
      goal = t.block<3, 1>(0, 3) + Eigen::Vector3d(0.05, -0.03, -0.04);
      goal_o = wxyz(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()).toRotationMatrix() * t.block<3, 3>(0, 0));
      CHECK(core.set_impedance_target(goal, goal_o) == TSK_OK);
      CHECK(TargetBridge::create(TargetBridge::default_config(), Eigen::Map<const Eigen::Vector3d>(out.reference_position),
                                 Eigen::Map<const Vector4>(out.reference_orientation), bridge) == TSK_OK);
      CHECK(bridge.set_target(goal, goal_o) == TSK_OK);
    }
    core.step(s, out);
    sim.state(in);
    if (k < 300) {
      // hold: the pose latched at start, at rest (taken from the core: the quaternion the core
      // derived from its own FK, so the input is the same to the last bit)
      std::copy(out.reference_position, out.reference_position + 3, in.target_position);
      std::copy(out.reference_orientation, out.reference_orientation + 4, in.target_orientation);
      in.target_time = in.time;
    } else {
      bridge.step(1e-3, ref);
      TargetBridge::to_input(ref, in.time, in);
    }
    plain.step(in, pout);
    status_differing += pout.status != out.controller_status;
    for (int i = 0; i < 7; ++i) {
      const bool d = std::memcmp(&out.tau[i], &pout.tau[i], sizeof(double)) != 0;
      if (d && first_differing < 0) first_differing = k;
      if (d && k < 300) ++differing_in_hold;
      max_difference = std::fmax(max_difference, std::abs(out.tau[i] - pout.tau[i]));
      differing += d;
    }
    sim.step(RobotLoop::torque(out));
  }
  Eigen::Matrix4d t;
  sim.tip_pose(t);
  std::printf("identical torques: %ld of 10500 values differ (first at cycle %ld, largest by %.3e N·m), %ld statuses differ; end error %.2e m\n",
              differing, first_differing, max_difference, status_differing, (t.block<3, 1>(0, 3) - goal).norm());
  // Hold: the same input to the last bit, the same torques to the last bit. Moving: the core's
  // bridge and this test's tsk_bridge get the same target, but the C boundary renormalises
  // every w-x-y-z array it is given (here the bridge's start orientation and each reference),
  // which moves the last bits of the input: the torques then agree to rounding (1e-12 N·m).
  CHECK(differing_in_hold == 0 && status_differing == 0);
  CHECK(max_difference < 1e-12);
  CHECK((t.block<3, 1>(0, 3) - goal).norm() < 0.01);  // the step was actually taken
}

int main() {
  state_conversion_and_frames();
  start_up_without_a_jump();
  every_mode_transition();
  nan_state_stops();
  stale_state_stops();
  stall_is_survived_without_a_jump();
  identical_to_the_plain_controller();
  return tsk_check_summary();
}
