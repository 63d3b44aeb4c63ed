// C++ wrapper test, control: a configured controller (end-effector-frame gains, softer z)
// follows a SpaceMouse operator whose 30 Hz readings are integrated into targets and bridged to
// 1 kHz, in the built-in simulator; the throwing set-up calls report the failing field; the
// teleoperation laws and the mapping through Eigen types equal the hand-computed values.
#include <teleskill/teleskill.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "tsk_check.h"

using teleskill::Controller;
using teleskill::Model;
using teleskill::Simulator;
using teleskill::SpaceMouse;
using teleskill::TargetBridge;
using teleskill::TeleopMapping;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Vector7 = Eigen::Matrix<double, 7, 1>;

static const Vector7 kReady = (Vector7() << 0.0, -M_PI / 4, 0.0, -3 * M_PI / 4, 0.0, M_PI / 2, M_PI / 4).finished();

static void configured_loop_follows_spacemouse() {
  Model model = Model::panda_or_throw();
  tsk_controller_config cfg = teleskill::default_controller_config_or_throw(model);
  cfg.impedance.gain_frame = TSK_FRAME_END_EFFECTOR;
  cfg.impedance.stiffness[2] = 800.0;
  cfg.impedance.integral_gain[0] = cfg.impedance.integral_gain[1] = cfg.impedance.integral_gain[2] = 200.0;
  Controller ctrl = Controller::create_or_throw(model, cfg);
  tsk_controller_config back{};
  CHECK(ctrl.config(back) == TSK_OK && back.impedance.gain_frame == TSK_FRAME_END_EFFECTOR && back.impedance.stiffness[2] == 800.0);

  tsk_simulator_config sc = teleskill::default_simulator_config();
  sc.joint_damping = 0.1;
  Simulator sim = Simulator::create_or_throw(model, sc, kReady);
  Eigen::Matrix4d t0;
  CHECK(sim.tip_pose(t0) == TSK_OK && t0(3, 3) == 1.0);
  const Eigen::Vector3d p0 = t0.block<3, 1>(0, 3);
  const Eigen::Quaterniond q0(Eigen::Matrix3d(t0.block<3, 3>(0, 0)));
  const Eigen::Matrix<double, 4, 1> q0v(q0.w(), q0.x(), q0.y(), q0.z());

  SpaceMouse mouse;
  tsk_spacemouse_config mc = SpaceMouse::default_config();
  CHECK(SpaceMouse::create(mc, p0, q0v, mouse) == TSK_OK);
  TargetBridge bridge = TargetBridge::create_or_throw(TargetBridge::default_config(), p0, q0v);

  tsk_control_input in;
  tsk_control_output out;
  std::memset(&in, 0, sizeof in);
  Eigen::Vector3d target = p0;
  Eigen::Matrix<double, 4, 1> target_q = q0v;
  tsk_reference ref;
  bool ok = true;
  // the operator pushes the cap forward (+x, 0.45 of full scale) for 1 s, then lets go
  for (int k = 0; k < 3000; ++k) {
    if (k % 33 == 0) {  // a 30 Hz device
      Vector6 twist = Vector6::Zero();
      if (k < 1000) twist[0] = 0.5;
      ok &= mouse.update(twist, 0.033, target, target_q) == TSK_OK;
      ok &= bridge.set_target(target, target_q) == TSK_OK;
    }
    ok &= bridge.step(1e-3, ref) == TSK_OK;
    ok &= sim.state(in) == TSK_OK;
    TargetBridge::to_input(ref, in.time, in);
    ok &= ctrl.step(in, out) == TSK_OK && out.status == 0;
    ok &= sim.step(Eigen::Map<const Vector7>(out.tau)) == TSK_OK;
  }
  CHECK(ok);
  // 31 device periods of (0.5 − 0.05)·0.1 m/s·0.033 s each (k = 0, 33, …, 990)
  const double expected = 31 * 0.45 * 0.1 * 0.033;
  Eigen::Matrix4d t1;
  CHECK(sim.tip_pose(t1) == TSK_OK);
  std::printf("spacemouse: target moved %.5f m (expected %.5f), tip %.5f m, |error| %.2e m\n", target.x() - p0.x(), expected, t1(0, 3) - p0.x(),
              (t1.block<3, 1>(0, 3) - target).norm());
  CHECK(std::abs((target.x() - p0.x()) - expected) < 1e-12);
  CHECK((t1.block<3, 1>(0, 3) - target).norm() < 1e-3);
  tsk_controller_counters cc{};
  CHECK(ctrl.counters(cc) == TSK_OK && cc.steps == 3000 && cc.non_finite == 0);

  // set-up errors throw with the field's name; the loop calls only return statuses
  tsk_controller_config bad = cfg;
  bad.hybrid.force_damping[3] = -2.0;
  bool threw = false;
  try {
    Controller::create_or_throw(model, bad);
  } catch (const teleskill::Error& e) {
    threw = e.status() == TSK_ERR_CONFIG && std::strstr(e.what(), "hybrid.force_damping[3]") != nullptr;
  }
  CHECK(threw);
  Vector6 z = Vector6::Constant(0.8);
  CHECK(ctrl.set_damping_ratio(z) == TSK_OK);
  z[0] = -1;
  CHECK(ctrl.set_damping_ratio(z) == TSK_ERR_CONFIG);
  CHECK(ctrl.set_last_sent(Vector7::Zero()) == TSK_OK);
  CHECK(sim.set_external_wrench(Vector6::Zero()) == TSK_OK);
}

static void laws_and_mapping() {
  Vector6 k = Vector6::Constant(50.0), d = Vector6::Constant(5.0);
  Vector6 xm = Vector6::Zero(), xr = Vector6::Zero(), vr = Vector6::Zero(), f;
  xm[1] = 0.1;
  vr[1] = 0.2;
  CHECK(teleskill::teleop::follower_force(k, d, 2.0, xm, xr, vr, f) == TSK_OK);
  CHECK(std::abs(f[1] - (50.0 * 0.2 - 5.0 * 0.2)) < 1e-12 && f[0] == 0.0);
  Vector6 fe = Vector6::Zero(), u;
  fe[2] = 8.0;
  CHECK(teleskill::teleop::leader_feedback(Vector6::Constant(0.5), Vector6::Zero(), fe, Vector6::Zero(), u) == TSK_OK && u[2] == 4.0);  // restoring: f_e is the environment's force on the follower

  Eigen::Matrix3d r = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  TeleopMapping m;
  const Eigen::Matrix<double, 4, 1> id(1, 0, 0, 0);
  CHECK(TeleopMapping::create(r, 2.0, 1.0, Eigen::Vector3d(0.5, 0, 0.4), id, m) == TSK_OK);
  Eigen::Vector3d tp;
  Eigen::Matrix<double, 4, 1> tq;
  CHECK(m.update(Eigen::Vector3d(0, 0, 0), id, true, tp, tq) == TSK_OK && m.engaged());
  CHECK(m.update(Eigen::Vector3d(0.01, 0, 0), id, true, tp, tq) == TSK_OK);
  CHECK((tp - Eigen::Vector3d(0.5, 0.02, 0.4)).norm() < 1e-12);  // leader x → robot y, doubled
  Eigen::Matrix3d not_rotation = r * 1.5;
  TeleopMapping m2;
  CHECK(TeleopMapping::create(not_rotation, 2.0, 1.0, tp, id, m2) == TSK_ERR_INVALID_PARAMETER);
}

// A failed create leaves the wrapper object as it was (outputs only on success, also in C++);
// the dynamics' frame, FK-only and singularity calls agree with the pipeline's tip pose.
static void failed_create_keeps_the_object_and_dynamics_extras() {
  Model model = Model::panda_or_throw();
  TargetBridge b = TargetBridge::create_or_throw(TargetBridge::default_config(), Eigen::Vector3d(0.3, 0, 0.5),
                                                 Eigen::Matrix<double, 4, 1>(1, 0, 0, 0));
  tsk_reference r{};
  CHECK(b.step(1e-3, r) == TSK_OK && r.position[0] == 0.3);
  tsk_bridge_config bad = TargetBridge::default_config();
  bad.max_jerk[0] = -1.0;
  CHECK(TargetBridge::create(bad, Eigen::Vector3d::Zero(), Eigen::Matrix<double, 4, 1>(1, 0, 0, 0), b) == TSK_ERR_CONFIG);
  CHECK(b.step(1e-3, r) == TSK_OK && r.position[0] == 0.3);  // still the first bridge
  Controller c = Controller::create_or_throw(model);
  tsk_controller_config cfg = teleskill::default_controller_config_or_throw(model);
  cfg.period = 0.0;
  CHECK(Controller::create(model, cfg, c) == TSK_ERR_CONFIG);
  tsk_controller_counters cc{};
  CHECK(c.counters(cc) == TSK_OK);  // the Panda-default controller survived
  CHECK(c.set_load(0.5, Eigen::Vector3d(0, 0, 0.03), Eigen::Matrix3d::Identity() * 1e-3) == TSK_OK);

  teleskill::Dynamics<7> dyn = teleskill::Dynamics<7>::create_or_throw(model);
  CHECK(dyn.forward_kinematics(model, kReady) == TSK_OK);
  Eigen::Matrix4d tip, link8;
  size_t frame = 0;
  CHECK(model.frame_index("panda_link8", frame) == TSK_OK);
  CHECK(dyn.tip_pose(tip) == TSK_OK && dyn.frame_pose(model, frame, link8) == TSK_OK);
  CHECK((tip - link8).cwiseAbs().maxCoeff() == 0.0);
  CHECK(model.frame_index("no_such_link", frame) != TSK_OK);
  CHECK(dyn.pipeline(model, kReady, Vector7::Zero()) == TSK_OK);
  tsk_singularity_metrics sm{};
  Eigen::Matrix<double, 6, 7> j;
  CHECK(dyn.singularity_metrics(sm) == TSK_OK && dyn.jacobian_base(j) == TSK_OK);
  const double manip = std::sqrt((j * j.transpose()).determinant());
  CHECK(std::abs(sm.manipulability - manip) < 1e-12 * manip);
  Eigen::VectorXd lo, hi;
  CHECK(model.position_limits(lo, hi) == TSK_OK && lo.size() == 7 && std::abs(hi[3] - (-0.0698)) < 1e-12);
}

int main() {
  failed_create_keeps_the_object_and_dynamics_extras();
  configured_loop_follows_spacemouse();
  laws_and_mapping();
  return tsk_check_summary();
}
