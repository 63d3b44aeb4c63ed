/* C ABI contract test, robot loop core: the FR3 model, options, start-up seeded from tau_J_d,
 * every phase transition, NaN / stale states, the controlled frame (F_T_EE) and torques equal
 * to tsk_controller_step on the same input. Closed loops run on the built-in simulator, which
 * adds gravity itself like a Franka. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsk_check.h"

/* inside the FR3's limits (q4 ≤ −0.1518, q6 ≥ 0.5445) */
static const double Q0[7] = {0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785};

static void sim_state(const tsk_simulator* sim, tsk_robot_state* s) {
  double wrench[6];
  memset(s, 0, sizeof *s);
  CHECK(tsk_simulator_state(sim, s->q, s->dq, &s->time, wrench) == TSK_OK);
  CHECK(tsk_simulator_tip_pose(sim, s->O_T_EE, 16) == TSK_OK);
}

static double max_abs_diff(const double* a, const double* b, int n) {
  double m = 0;
  for (int i = 0; i < n; ++i) m = fmax(m, fabs(a[i] - b[i]));
  return m;
}

static void arguments(const tsk_model* fr3, const tsk_model* two_dof) {
  tsk_robot_options opt;
  CHECK(tsk_robot_options_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_options_default(&opt) == TSK_OK);
  CHECK(opt.gravity == TSK_GRAVITY_ROBOT_ADDS && !opt.use_F_T_EE && opt.F_T_EE[0] == 1.0 && opt.F_T_EE[15] == 1.0);
  CHECK(opt.max_state_gap == 0.1 && opt.max_repeated_states == 20 && opt.hold_posture);
  tsk_robot* r = (tsk_robot*)0x1;
  CHECK(tsk_robot_new(NULL, NULL, NULL, &r) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_new(fr3, NULL, NULL, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_new(two_dof, NULL, NULL, &r) == TSK_ERR_SIZE_MISMATCH);
  tsk_robot_options bad = opt;
  bad.gravity = 7;
  CHECK(tsk_robot_new(fr3, NULL, &bad, &r) == TSK_ERR_INVALID_PARAMETER);
  bad = opt;
  bad.max_state_gap = -1;
  CHECK(tsk_robot_new(fr3, NULL, &bad, &r) == TSK_ERR_CONFIG);
  bad = opt;
  bad.use_F_T_EE = 1;
  bad.F_T_EE[3] = 0.5; /* a row-major matrix: translation in the last row */
  CHECK(tsk_robot_new(fr3, NULL, &bad, &r) == TSK_ERR_NOT_A_TRANSFORM);
  tsk_controller_config cfg;
  CHECK(tsk_controller_config_default(fr3, &cfg) == TSK_OK);
  /* the FR3's own limits reach the safety layer and null space */
  CHECK(cfg.safety.joint_upper[3] == -0.1518 && cfg.safety.joint_lower[5] == 0.5445 && cfg.nullspace.joint_upper[0] == 2.7437);
  cfg.safety.tau_rate_max = 0;
  CHECK(tsk_robot_new(fr3, &cfg, NULL, &r) == TSK_ERR_CONFIG);
  CHECK(r == (tsk_robot*)0x1);
  CHECK(tsk_robot_new(fr3, NULL, &opt, &r) == TSK_OK);
  tsk_robot_state s;
  memset(&s, 0, sizeof s);
  memcpy(s.q, Q0, sizeof Q0);
  tsk_robot_output out;
  CHECK(tsk_robot_step(NULL, &s, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_step(r, NULL, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_step(r, &s, NULL) == TSK_ERR_NULL_POINTER);
  /* idle: zero torque, controller not run */
  s.tau_J_d[0] = 3.0;
  CHECK(tsk_robot_step(r, &s, &out) == TSK_OK && out.phase == TSK_ROBOT_IDLE && out.controller_status == -1 && out.tau[0] == 0.0);
  const double p[3] = {0.4, 0, 0.4}, q[4] = {0, 1, 0, 0}, w[6] = {0};
  CHECK(tsk_robot_set_impedance_target(r, p, q) == TSK_ERR_ROBOT_PHASE);
  CHECK(tsk_robot_set_hold(r) == TSK_ERR_ROBOT_PHASE);
  CHECK(tsk_robot_recover(r, &s) == TSK_ERR_ROBOT_PHASE);
  CHECK(tsk_robot_set_skill(r, NULL, NULL) == TSK_ERR_ROBOT_PHASE);
  CHECK(tsk_robot_start(r, NULL) == TSK_ERR_NULL_POINTER);
  tsk_robot_state nan_state = s;
  nan_state.dq[3] = NAN;
  CHECK(tsk_robot_start(r, &nan_state) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_robot_start(r, &s) == TSK_OK);
  CHECK(tsk_robot_start(r, &s) == TSK_ERR_ROBOT_PHASE);
  CHECK(tsk_robot_set_impedance_target(r, NULL, q) == TSK_ERR_NULL_POINTER);
  const double nan_p[3] = {NAN, 0, 0}, zero_q[4] = {0, 0, 0, 0};
  CHECK(tsk_robot_set_impedance_target(r, nan_p, q) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_robot_set_impedance_target(r, p, zero_q) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_robot_set_hybrid(r, p, q, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_set_hybrid(r, p, q, w) == TSK_OK);
  CHECK(tsk_robot_set_follow_target(r, p, q, NAN) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_robot_set_skill(r, p, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_set_skill(r, NULL, NULL) == TSK_ERR_ROBOT_NO_SKILL);
  CHECK(strcmp(tsk_status_str(TSK_ERR_ROBOT_PHASE), "unknown status") != 0);
  CHECK(strcmp(tsk_status_str(TSK_ERR_ROBOT_NO_SKILL), "unknown status") != 0);
  double m;
  CHECK(tsk_robot_start_frame_mismatch(NULL, &m) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_start_frame_mismatch(r, NULL) == TSK_ERR_NULL_POINTER);
  double pose[16];
  CHECK(tsk_robot_controlled_pose(r, NULL, pose) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_controlled_pose(r, Q0, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_load_skill(r, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_request_stop(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_report_error(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_shutdown(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_shutdown(r) == TSK_OK);
  tsk_robot_free(r);
  tsk_robot_free(NULL);
}

/* start-up, the step, the stop, recovery, stale states, equality with tsk_controller_step */
static void closed_loop(const tsk_model* fr3) {
  tsk_robot* r = NULL;
  CHECK(tsk_robot_new(fr3, NULL, NULL, &r) == TSK_OK);
  tsk_controller* c = NULL;
  tsk_controller_config cfg;
  CHECK(tsk_controller_config_default(fr3, &cfg) == TSK_OK);
  CHECK(tsk_controller_new(fr3, &cfg, &c) == TSK_OK);
  tsk_simulator* sim = NULL;
  CHECK(tsk_simulator_new(fr3, Q0, 7, -10.0, &sim) == TSK_OK);
  tsk_robot_state s;
  sim_state(sim, &s);
  /* a last command that is not zero, and a measured torque full of gravity */
  for (int i = 0; i < 7; ++i) {
    s.tau_J_d[i] = 0.5 * (i + 1) * (i % 2 ? -1 : 1);
    s.tau_J[i] = s.tau_J_d[i] + (i == 1 ? -25.0 : 3.0);
  }
  CHECK(tsk_robot_start(r, &s) == TSK_OK);
  double mismatch = -1;
  CHECK(tsk_robot_start_frame_mismatch(r, &mismatch) == TSK_OK && mismatch < 1e-9);
  CHECK(tsk_controller_set_last_sent(c, s.tau_J_d, 7) == TSK_OK);
  double pose[16];
  CHECK(tsk_robot_controlled_pose(r, Q0, pose) == TSK_OK && max_abs_diff(pose, s.O_T_EE, 16) < 1e-12);
  tsk_control_input in;
  memset(&in, 0, sizeof in);
  in.target_position[0] = pose[12];
  in.target_position[1] = pose[13];
  in.target_position[2] = pose[14];
  tsk_robot_output out;
  double last[7];
  memcpy(last, s.tau_J_d, sizeof last);
  double max_rate = 0, max_diff = 0;
  for (int k = 0; k < 400; ++k) {
    sim_state(sim, &s);
    CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
    if (k == 0) {
      memcpy(in.target_orientation, out.reference_orientation, sizeof in.target_orientation);
      memcpy(in.posture, Q0, sizeof in.posture);
      in.use_posture = 1;
    }
    in.time = s.time;
    in.target_time = s.time;
    memcpy(in.q, s.q, sizeof in.q);
    memcpy(in.dq, s.dq, sizeof in.dq);
    tsk_control_output cout;
    CHECK(tsk_controller_step(c, &in, &cout) == TSK_OK);
    max_diff = fmax(max_diff, max_abs_diff(out.tau, cout.tau, 7));
    max_rate = fmax(max_rate, max_abs_diff(out.tau, last, 7));
    memcpy(last, out.tau, sizeof last);
    CHECK(tsk_simulator_step(sim, out.tau, 7) == TSK_OK);
  }
  /* the same law on the same input; the C controller re-normalises the target quaternion, so
   * equality holds to rounding (the Rust test checks bit equality on the Rust API) */
  CHECK(max_diff < 1e-12);
  CHECK(max_rate <= 0.9 + 1e-12);
  CHECK(out.phase == TSK_ROBOT_RUNNING && out.mode == TSK_ROBOT_MODE_HOLD && out.tracking_error < 1e-4);
  /* a 3 cm impedance step settles */
  const double goal[3] = {pose[12] + 0.03, pose[13], pose[14]};
  CHECK(tsk_robot_set_impedance_target(r, goal, out.reference_orientation) == TSK_OK);
  for (int k = 0; k < 2000; ++k) {
    sim_state(sim, &s);
    CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
    max_rate = fmax(max_rate, max_abs_diff(out.tau, last, 7));
    memcpy(last, out.tau, sizeof last);
    CHECK(tsk_simulator_step(sim, out.tau, 7) == TSK_OK);
  }
  CHECK(out.mode == TSK_ROBOT_MODE_IMPEDANCE && fabs(out.position[0] - goal[0]) < 2e-3);
  /* the stop ramps; mode calls are refused until recovery */
  CHECK(tsk_robot_request_stop(r) == TSK_OK);
  for (int k = 0; k < 700; ++k) {
    sim_state(sim, &s);
    CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
    max_rate = fmax(max_rate, max_abs_diff(out.tau, last, 7));
    memcpy(last, out.tau, sizeof last);
    CHECK(tsk_simulator_step(sim, out.tau, 7) == TSK_OK);
  }
  CHECK(out.phase == TSK_ROBOT_COMPLIANT_STOP && out.stop_reason == 1 && out.ramp == 0.0 && out.controller_status == TSK_CTRL_STOPPED);
  CHECK(tsk_robot_set_hold(r) == TSK_ERR_ROBOT_PHASE);
  sim_state(sim, &s);
  memcpy(s.tau_J_d, last, sizeof last);
  CHECK(tsk_robot_recover(r, &s) == TSK_OK);
  CHECK(tsk_robot_step(r, &s, &out) == TSK_OK && out.phase == TSK_ROBOT_RECOVERED);
  CHECK(tsk_robot_set_hold(r) == TSK_OK);
  /* a non-finite state: compliant stop, finite torque within one rate step */
  tsk_robot_state bad = s;
  bad.time += 1e-3;
  bad.q[2] = NAN;
  CHECK(tsk_robot_step(r, &bad, &out) == TSK_OK && out.phase == TSK_ROBOT_COMPLIANT_STOP && out.stop_reason == 2);
  for (int i = 0; i < 7; ++i) CHECK(isfinite(out.tau[i]));
  /* driver error → error → recovered */
  CHECK(tsk_robot_report_error(r) == TSK_OK);
  CHECK(tsk_robot_step(r, &s, &out) == TSK_OK && out.phase == TSK_ROBOT_ERROR && out.stop_reason == 6);
  CHECK(tsk_robot_recover(r, &s) == TSK_OK);
  /* repeated states re-send the last command, then count as stale */
  s.time += 1e-3;
  CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
  double sent[7];
  memcpy(sent, out.tau, sizeof sent);
  for (int k = 0; k < 25; ++k) CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
  CHECK(out.phase == TSK_ROBOT_COMPLIANT_STOP && out.stop_reason == 3);
  CHECK(max_abs_diff(out.tau, sent, 7) <= 0.9 + 1e-12);
  tsk_simulator_free(sim);
  tsk_controller_free(c);
  tsk_robot_free(r);
}

/* a skill learned in memory plays back from the current pose */
static void skill_playback(const tsk_model* fr3) {
  tsk_robot* r = NULL;
  CHECK(tsk_robot_new(fr3, NULL, NULL, &r) == TSK_OK);
  tsk_simulator* sim = NULL;
  CHECK(tsk_simulator_new(fr3, Q0, 7, -10.0, &sim) == TSK_OK);
  tsk_robot_state s;
  sim_state(sim, &s);
  double pose[16];
  CHECK(tsk_robot_controlled_pose(r, Q0, pose) == TSK_OK);
  enum { N = 1001 };
  double* demo = malloc(sizeof(double) * N * 4);
  for (int i = 0; i < N; ++i) {
    double t = i * 1e-3, u = t / 1.0, sm = 10 * u * u * u - 15 * u * u * u * u + 6 * u * u * u * u * u;
    demo[4 * i] = t;
    demo[4 * i + 1] = pose[12];
    demo[4 * i + 2] = pose[13] + 0.06 * sm;
    demo[4 * i + 3] = pose[14];
  }
  tsk_skill* skill = NULL;
  CHECK(tsk_skill_fit(demo, N, 4, 0, "line", &skill) == TSK_OK);
  free(demo);
  CHECK(tsk_robot_load_skill(r, skill) == TSK_OK);
  CHECK(tsk_robot_start(r, &s) == TSK_OK);
  CHECK(tsk_robot_set_skill(r, NULL, NULL) == TSK_OK);
  tsk_robot_output out;
  double worst = 0;
  for (int k = 0; k < 1600; ++k) {
    sim_state(sim, &s);
    CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
    worst = fmax(worst, out.tracking_error);
    CHECK(tsk_simulator_step(sim, out.tau, 7) == TSK_OK);
  }
  CHECK(out.mode == TSK_ROBOT_MODE_SKILL && out.skill_time > 1.0);
  CHECK(fabs(out.position[1] - (pose[13] + 0.06)) < 2e-3);
  CHECK(worst < 2e-3);
  /* an explicit goal */
  const double g[3] = {pose[12], pose[13], pose[14]};
  CHECK(tsk_robot_set_skill(r, g, out.orientation) == TSK_OK);
  tsk_skill_free(skill);
  tsk_simulator_free(sim);
  tsk_robot_free(r);
}

/* F_T_EE: the controlled frame is the TCP; its pose is flange · F_T_EE */
static void tcp_frame(const tsk_model* fr3) {
  tsk_robot_options opt;
  CHECK(tsk_robot_options_default(&opt) == TSK_OK);
  opt.use_F_T_EE = 1;
  opt.F_T_EE[14] = 0.1034; /* along flange z */
  tsk_robot* tcp = NULL;
  tsk_robot* flange = NULL;
  CHECK(tsk_robot_new(fr3, NULL, &opt, &tcp) == TSK_OK);
  CHECK(tsk_robot_new(fr3, NULL, NULL, &flange) == TSK_OK);
  double a[16], b[16];
  CHECK(tsk_robot_controlled_pose(tcp, Q0, a) == TSK_OK);
  CHECK(tsk_robot_controlled_pose(flange, Q0, b) == TSK_OK);
  for (int i = 0; i < 3; ++i) CHECK(fabs(a[12 + i] - (b[12 + i] + 0.1034 * b[8 + i])) < 1e-12);
  /* a state whose O_T_EE is the flange: the start reports the 0.1034 m mismatch */
  tsk_robot_state s;
  memset(&s, 0, sizeof s);
  memcpy(s.q, Q0, sizeof Q0);
  memcpy(s.O_T_EE, b, sizeof b);
  CHECK(tsk_robot_start(tcp, &s) == TSK_OK);
  double m = 0;
  CHECK(tsk_robot_start_frame_mismatch(tcp, &m) == TSK_OK && fabs(m - 0.1034) < 1e-9);
  tsk_robot_free(tcp);
  tsk_robot_free(flange);
}

int main(void) {
  tsk_model* fr3 = NULL;
  tsk_model* panda = NULL;
  CHECK(tsk_model_new_fr3(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_new_fr3(&fr3) == TSK_OK);
  CHECK(tsk_model_new_panda(&panda) == TSK_OK);
  double lo[7], hi[7];
  CHECK(tsk_model_position_limits(fr3, lo, hi, 7) == TSK_OK && hi[3] == -0.1518 && lo[5] == 0.5445 && hi[5] == 4.5169);
  const char* urdf =
      "<robot name='two'><link name='a'/><link name='b'><inertial><mass value='1'/><inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"
      "<link name='c'><inertial><mass value='1'/><inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"
      "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
      "<joint name='j2' type='revolute'><parent link='b'/><child link='c'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>";
  tsk_model* two = NULL;
  CHECK(tsk_model_new_from_urdf_string(urdf, "c", NULL, NULL, 0, &two) == TSK_OK);
  arguments(fr3, two);
  closed_loop(fr3);
  skill_playback(fr3);
  tcp_frame(fr3);
  tsk_model_free(two);
  tsk_model_free(panda);
  tsk_model_free(fr3);
  return tsk_check_summary();
}
