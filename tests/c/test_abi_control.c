/* C ABI contract test, control: the full controller configuration, the simulator settings,
 * the target bridge, the teleoperation laws, the leader mapping and the SpaceMouse integrator.
 * Bad inputs give the documented status with outputs untouched; good paths are checked on
 * closed loops in the built-in simulator (a 20°-sloped plane pressed with 10 N in a task frame,
 * a bridged 10 cm reach) and against hand-computed values of eqs 3.18, 3.19 and 7.32. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tsk_check.h"

static const double READY[7] = {0.0, -0.78539816339744830962, 0.0, -2.35619449019234492885, 0.0, 1.57079632679489661923, 0.78539816339744830962};
static const double IDENTITY3[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
static const double QUAT_ID[4] = {1, 0, 0, 0};

static double norm3(const double* v) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* Limits on what a user can ask, through the C ABI: the new safety fields' defaults and
   validation, then a 5 m min-jerk reach with the built-in simulator: joint speeds stay within
   the Panda limits, the flags name the limits that acted, and the counters count them. */
static void limit_checks(const tsk_model* panda) {
  static const double vmax[7] = {2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61};
  tsk_controller_config cfg;
  CHECK(tsk_controller_config_default(panda, &cfg) == TSK_OK);
  CHECK(memcmp(cfg.safety.joint_velocity_max, vmax, sizeof vmax) == 0);
  CHECK(cfg.safety.max_cartesian_speed[0] == 1.0 && cfg.safety.velocity_brake_time > 0.0);
  tsk_controller* c = (tsk_controller*)0x1;
  tsk_controller_config bad = cfg;
  bad.safety.joint_velocity_max[4] = -1.0;
  char msg[256];
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "safety.joint_velocity_max[4]") != NULL);
  bad = cfg;
  bad.safety.joint_velocity_brake_start = 1.5;
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  bad = cfg;
  bad.safety.max_cartesian_acceleration[1] = NAN;
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  CHECK(c == (tsk_controller*)0x1);

  CHECK(tsk_controller_new(panda, &cfg, &c) == TSK_OK);
  tsk_simulator* s = NULL;
  CHECK(tsk_simulator_new(panda, READY, 7, NAN, &s) == TSK_OK);
  double t[16];
  CHECK(tsk_simulator_tip_pose(s, t, 16) == TSK_OK);
  const double p0[3] = {t[12], t[13], t[14]};
  double qq[7], dq[7], time = 0.0, w[6];
  tsk_control_input in;
  memset(&in, 0, sizeof in);
  memcpy(in.target_orientation, QUAT_ID, sizeof QUAT_ID);
  tsk_control_output out;
  /* the tip's orientation as the target: from the first step's output */
  CHECK(tsk_simulator_state(s, qq, dq, &time, w) == TSK_OK);
  memcpy(in.q, qq, sizeof qq);
  memcpy(in.target_position, p0, sizeof p0);
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  memcpy(in.target_orientation, out.orientation, sizeof out.orientation);
  uint32_t acted = 0;
  double worst = 0.0;
  const double dist = 5.0, T = 2.0;
  for (int k = 0; k < 3000; ++k) {
    CHECK(tsk_simulator_state(s, qq, dq, &time, w) == TSK_OK);
    double x = time / T > 1.0 ? 1.0 : time / T;
    double sp = x * x * x * (10 - 15 * x + 6 * x * x), ds = time < T ? 30 * x * x * (1 - x) * (1 - x) / T : 0.0;
    double dds = time < T ? 60 * x * (1 - x) * (1 - 2 * x) / (T * T) : 0.0;
    in.time = time;
    in.target_time = time;
    memcpy(in.q, qq, sizeof qq);
    memcpy(in.dq, dq, sizeof dq);
    in.target_position[1] = p0[1] + dist * sp;
    in.target_velocity[1] = dist * ds;
    in.target_acceleration[1] = dist * dds;
    CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
    CHECK(out.status != TSK_CTRL_NON_FINITE);
    acted |= out.safety_flags;
    CHECK(tsk_simulator_step(s, out.tau, 7) == TSK_OK);
    for (int i = 0; i < 7; ++i) {
      CHECK(isfinite(out.tau[i]) && isfinite(dq[i]));
      if (fabs(dq[i]) / vmax[i] > worst) worst = fabs(dq[i]) / vmax[i];
    }
  }
  CHECK(worst < 1.0);
  CHECK(acted & TSK_SAFETY_WORKSPACE);
  CHECK(acted & TSK_SAFETY_FEEDFORWARD);
  CHECK(acted & TSK_SAFETY_POSE_ERROR);
  tsk_controller_counters n;
  CHECK(tsk_controller_counters_get(c, &n) == TSK_OK);
  CHECK(n.feedforward > 0 && n.pose_error > 0 && n.workspace > 0);
  tsk_simulator_free(s);
  tsk_controller_free(c);
}

static void config_checks(const tsk_model* panda, const tsk_model* two_dof) {
  tsk_controller_config cfg;
  CHECK(tsk_controller_config_default(NULL, &cfg) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_config_default(panda, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_config_default(two_dof, &cfg) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_controller_config_default(panda, &cfg) == TSK_OK);
  /* the documented defaults */
  CHECK(cfg.impedance.stiffness[0] == 2000.0 && cfg.impedance.stiffness[5] == 150.0);
  CHECK(cfg.impedance.damping_mode == TSK_DAMPING_RATIO && cfg.impedance.gain_frame == TSK_FRAME_BASE);
  CHECK(cfg.hybrid.position_axes[0] && !cfg.hybrid.position_axes[2]);
  CHECK(cfg.safety.tau_max[0] == 87.0 && cfg.safety.tau_max[6] == 12.0 && cfg.safety.tau_rate_max == 0.9);
  CHECK(cfg.period == 1e-3 && cfg.coriolis_compensation && !cfg.gravity_compensation);
  CHECK(fabs(cfg.safety.joint_upper[3] - (-0.0698)) < 1e-12);

  tsk_controller* c = (tsk_controller*)0x1;
  CHECK(tsk_controller_new(NULL, &cfg, &c) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_new(panda, NULL, &c) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_new(panda, &cfg, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_new(two_dof, &cfg, &c) == TSK_ERR_SIZE_MISMATCH);
  char msg[256];
  tsk_controller_config bad = cfg;
  bad.impedance.gain_frame = 9;
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_INVALID_PARAMETER);
  bad = cfg;
  bad.impedance.damping_mode = -1;
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_INVALID_PARAMETER);
  bad = cfg;
  bad.safety.tau_rate_max = -1.0;
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "safety.tau_rate_max") != NULL);
  bad = cfg;
  bad.impedance.stiffness[4] = NAN;
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "impedance.stiffness[4]") != NULL);
  bad = cfg;
  bad.impedance.gain_frame = TSK_FRAME_TASK;
  bad.impedance.task_rotation[0] = 2.0; /* not a rotation */
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  bad = cfg;
  bad.safety.workspace_min[1] = bad.safety.workspace_max[1];
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  bad = cfg;
  bad.nullspace.joint_lower[2] = INFINITY;
  CHECK(tsk_controller_new(panda, &bad, &c) == TSK_ERR_CONFIG);
  CHECK(c == (tsk_controller*)0x1); /* untouched by every failure */

  /* a changed configuration is what the controller reports back */
  tsk_controller_config mine = cfg;
  mine.impedance.stiffness[1] = 1234.5;
  mine.impedance.gain_frame = TSK_FRAME_END_EFFECTOR;
  mine.nullspace.centring_gain = 2.5;
  mine.hybrid.force_i[2] = 3.0;
  mine.blend_time = 0.25;
  CHECK(tsk_controller_new(panda, &mine, &c) == TSK_OK);
  tsk_controller_config back;
  CHECK(tsk_controller_config_get(NULL, &back) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_config_get(c, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_config_get(c, &back) == TSK_OK);
  CHECK(back.impedance.stiffness[1] == 1234.5 && back.impedance.gain_frame == TSK_FRAME_END_EFFECTOR);
  CHECK(back.nullspace.centring_gain == 2.5 && back.hybrid.force_i[2] == 3.0 && back.blend_time == 0.25);
  CHECK(memcmp(back.safety.tau_max, cfg.safety.tau_max, sizeof cfg.safety.tau_max) == 0);

  const double z_ok[6] = {0.7, 0.7, 0.7, 1, 1, 1};
  const double z_neg[6] = {0.7, -0.7, 0.7, 1, 1, 1};
  const double z_nan[6] = {0.7, NAN, 0.7, 1, 1, 1};
  CHECK(tsk_controller_set_damping_ratio(NULL, z_ok, 6) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_set_damping_ratio(c, NULL, 6) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_set_damping_ratio(c, z_ok, 5) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_controller_set_damping_ratio(c, z_nan, 6) == TSK_ERR_NON_FINITE);
  CHECK(tsk_controller_set_damping_ratio(c, z_neg, 6) == TSK_ERR_CONFIG);
  CHECK(tsk_controller_set_damping_ratio(c, z_ok, 6) == TSK_OK);

  /* the first command is rate-limited against the torque the robot applies now */
  const double tau_now[7] = {5, -5, 3, 2, -1, 0.5, 0.2};
  const double tau_nan[7] = {5, -5, NAN, 2, -1, 0.5, 0.2};
  CHECK(tsk_controller_set_last_sent(NULL, tau_now, 7) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_set_last_sent(c, tau_now, 6) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_controller_set_last_sent(c, tau_nan, 7) == TSK_ERR_NON_FINITE);
  CHECK(tsk_controller_set_last_sent(c, tau_now, 7) == TSK_OK);
  tsk_control_input in;
  tsk_control_output out;
  memset(&in, 0, sizeof in);
  memcpy(in.q, READY, sizeof in.q);
  memcpy(in.target_orientation, QUAT_ID, sizeof QUAT_ID);
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  double worst = 0.0;
  for (int j = 0; j < 7; ++j) worst = fmax(worst, fabs(out.tau[j] - tau_now[j]));
  CHECK(worst <= 0.9 + 1e-12 && worst > 0.5); /* moved towards the law's torque, by at most one tick */
  CHECK((out.safety_flags & TSK_SAFETY_RATE_LIMITED) != 0);
  CHECK(out.stiffness[1] > 1234.4 && out.stiffness[1] < 1234.6); /* gains unchanged by a step */
  /* an unknown mode is refused without touching the output; any non-zero tsk_bool is true */
  tsk_control_output kept = out;
  in.mode = 7;
  CHECK(tsk_controller_step(c, &in, &out) == TSK_ERR_INVALID_PARAMETER && memcmp(&kept, &out, sizeof out) == 0);
  in.mode = TSK_MODE_IMPEDANCE;
  in.stop = 2;
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK && out.status == TSK_CTRL_RAMPING_DOWN);
  CHECK(tsk_controller_reset(c) == TSK_OK);
  in.stop = 0;
  tsk_controller_free(c);

  /* a load set on the controller's model copy: with gravity compensation on, the torque at rest
   * on target changes by exactly the change of g(q) that a model with that load predicts */
  tsk_controller_config gcfg = cfg;
  gcfg.gravity_compensation = 1;
  gcfg.safety.tau_rate_max = 100.0; /* no rate limiting in this comparison */
  CHECK(tsk_controller_new(panda, &gcfg, &c) == TSK_OK);
  memset(&in, 0, sizeof in);
  memcpy(in.q, READY, sizeof in.q);
  in.target_orientation[0] = 1.0;
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  memcpy(in.target_position, out.position, sizeof in.target_position);
  memcpy(in.target_orientation, out.orientation, sizeof in.target_orientation);
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  double tau_free[7];
  memcpy(tau_free, out.tau, sizeof tau_free);
  const double com[3] = {0.0, 0.0, 0.05}, inertia[9] = {1e-3, 0, 0, 0, 1e-3, 0, 0, 0, 1e-3}, nan3[3] = {0, NAN, 0};
  CHECK(tsk_controller_set_load(NULL, 1.0, com, inertia) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_set_load(c, 1.0, nan3, inertia) == TSK_ERR_NON_FINITE);
  CHECK(tsk_controller_set_load(c, -1.0, com, inertia) == TSK_ERR_MODEL);
  CHECK(tsk_controller_set_load(c, 1.0, com, inertia) == TSK_OK);
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  tsk_model* loaded = NULL;
  tsk_dynamics* dl = NULL;
  double g0[7], g1[7];
  const double zero7[7] = {0};
  CHECK(tsk_model_new_panda(&loaded) == TSK_OK && tsk_dynamics_new(loaded, &dl) == TSK_OK);
  CHECK(tsk_dynamics_pipeline(dl, loaded, READY, 7, zero7, 7) == TSK_OK && tsk_dynamics_get(dl, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g0, 7) == TSK_OK);
  CHECK(tsk_model_set_load(loaded, 1.0, com, inertia) == TSK_OK);
  CHECK(tsk_dynamics_pipeline(dl, loaded, READY, 7, zero7, 7) == TSK_OK && tsk_dynamics_get(dl, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g1, 7) == TSK_OK);
  double worst_g = 0.0, biggest = 0.0;
  for (int j = 0; j < 7; ++j) {
    worst_g = fmax(worst_g, fabs((out.tau[j] - tau_free[j]) - (g1[j] - g0[j])));
    biggest = fmax(biggest, fabs(g1[j] - g0[j]));
  }
  printf("load on the controller: |Δτ − Δg| %.2e N·m (Δg up to %.3f N·m)\n", worst_g, biggest);
  CHECK(biggest > 1.0 && worst_g < 1e-9);
  tsk_dynamics_free(dl);
  tsk_model_free(loaded);
  tsk_controller_free(c);
}

static void simulator_checks(const tsk_model* panda) {
  tsk_simulator_config sc;
  CHECK(tsk_simulator_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_simulator_config_default(&sc) == TSK_OK);
  CHECK(sc.dt == 1e-3 && sc.robot_adds_gravity && !sc.has_plane && sc.plane_normal[2] == 1.0 && sc.plane_stiffness == 2e4);
  tsk_simulator* s = (tsk_simulator*)0x1;
  CHECK(tsk_simulator_new_with_config(panda, NULL, READY, 7, &s) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_simulator_new_with_config(NULL, &sc, READY, 7, &s) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_simulator_new_with_config(panda, &sc, READY, 6, &s) == TSK_ERR_SIZE_MISMATCH);
  tsk_simulator_config bad = sc;
  bad.dt = 0.0;
  CHECK(tsk_simulator_new_with_config(panda, &bad, READY, 7, &s) == TSK_ERR_CONFIG);
  bad = sc;
  bad.has_plane = true;
  bad.plane_normal[0] = bad.plane_normal[1] = bad.plane_normal[2] = 0.0;
  CHECK(tsk_simulator_new_with_config(panda, &bad, READY, 7, &s) == TSK_ERR_CONFIG);
  bad = sc;
  bad.has_plane = true;
  bad.plane_slip_speed = 0.0;
  CHECK(tsk_simulator_new_with_config(panda, &bad, READY, 7, &s) == TSK_ERR_CONFIG);
  bad = sc;
  bad.joint_damping = NAN;
  CHECK(tsk_simulator_new_with_config(panda, &bad, READY, 7, &s) == TSK_ERR_CONFIG);
  CHECK(s == (tsk_simulator*)0x1);
  CHECK(tsk_simulator_new_with_config(panda, &sc, READY, 7, &s) == TSK_OK);

  /* tip pose: the libfranka column-major layout, identical to the dynamics' O_T_tip */
  double t[16], t_dyn[16];
  CHECK(tsk_simulator_tip_pose(NULL, t, 16) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_simulator_tip_pose(s, NULL, 16) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_simulator_tip_pose(s, t, 12) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_simulator_tip_pose(s, t, 16) == TSK_OK);
  tsk_dynamics* dyn = NULL;
  const double zero7[7] = {0};
  CHECK(tsk_dynamics_new(panda, &dyn) == TSK_OK);
  CHECK(tsk_dynamics_pipeline(dyn, panda, READY, 7, zero7, 7) == TSK_OK);
  CHECK(tsk_dynamics_get(dyn, TSK_O_T_TIP, TSK_COLUMN_MAJOR, t_dyn, 16) == TSK_OK);
  CHECK(memcmp(t, t_dyn, sizeof t) == 0 && t[15] == 1.0 && t[3] == 0.0);
  tsk_dynamics_free(dyn);

  /* an external push of 20 N along +y, held: the measured wrench reports it, the arm yields */
  const double push[6] = {0, 20, 0, 0, 0, 0};
  const double push_nan[6] = {0, NAN, 0, 0, 0, 0};
  CHECK(tsk_simulator_set_external_wrench(NULL, push, 6) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_simulator_set_external_wrench(s, push, 5) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_simulator_set_external_wrench(s, push_nan, 6) == TSK_ERR_NON_FINITE);
  CHECK(tsk_simulator_set_external_wrench(s, push, 6) == TSK_OK);
  for (int k = 0; k < 50; ++k) CHECK(tsk_simulator_step(s, zero7, 7) == TSK_OK);
  double w[6], t2[16];
  CHECK(tsk_simulator_state(s, NULL, NULL, NULL, w) == TSK_OK && w[1] == 20.0 && w[0] == 0.0);
  CHECK(tsk_simulator_tip_pose(s, t2, 16) == TSK_OK && t2[13] - t[13] > 1e-4); /* moved along +y */
  /* a load on the simulated arm (the firmware compensates it too, so the arm stays put) */
  const double com[3] = {0.0, 0.0, 0.05}, inertia[9] = {1e-3, 0, 0, 0, 1e-3, 0, 0, 0, 1e-3};
  CHECK(tsk_simulator_set_load(NULL, 1.0, com, inertia) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_simulator_set_load(s, -2.0, com, inertia) == TSK_ERR_MODEL);
  CHECK(tsk_simulator_set_load(s, 1.0, com, inertia) == TSK_OK);
  tsk_simulator_free(s);
}

/* 20°-sloped plane, task-frame gains: approach through the bridge, then press 10 N along the
 * normal in hybrid mode; the contact force settles at 10 N and the in-plane position holds. */
static void sloped_plane_closed_loop(const tsk_model* panda) {
  const double tilt = 20.0 * M_PI / 180.0, ct = cos(tilt), st = sin(tilt);
  const double rf[9] = {ct, 0, -st, 0, 1, 0, st, 0, ct}; /* rotation about y, column-major */
  const double n[3] = {st, 0, ct};                         /* rf · z */
  tsk_controller_config cfg;
  CHECK(tsk_controller_config_default(panda, &cfg) == TSK_OK);
  cfg.impedance.gain_frame = TSK_FRAME_TASK;
  memcpy(cfg.impedance.task_rotation, rf, sizeof rf);
  tsk_controller* c = NULL;
  CHECK(tsk_controller_new(panda, &cfg, &c) == TSK_OK);

  double t0[16];
  tsk_simulator_config sc;
  tsk_simulator* probe = NULL;
  CHECK(tsk_simulator_config_default(&sc) == TSK_OK);
  CHECK(tsk_simulator_new_with_config(panda, &sc, READY, 7, &probe) == TSK_OK);
  CHECK(tsk_simulator_tip_pose(probe, t0, 16) == TSK_OK);
  tsk_simulator_free(probe);
  const double p0[3] = {t0[12], t0[13], t0[14]};
  sc.has_plane = true;
  for (int i = 0; i < 3; ++i) {
    sc.plane_point[i] = p0[i] - n[i] * 0.01;
    sc.plane_normal[i] = n[i];
  }
  tsk_simulator* s = NULL;
  CHECK(tsk_simulator_new_with_config(panda, &sc, READY, 7, &s) == TSK_OK);

  tsk_control_input in;
  tsk_control_output out;
  memset(&in, 0, sizeof in);
  CHECK(tsk_simulator_state(s, in.q, in.dq, &in.time, in.wrench_ext) == TSK_OK);
  memcpy(in.target_position, p0, sizeof p0);
  memcpy(in.target_orientation, QUAT_ID, sizeof QUAT_ID);
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  double q_tip[4];
  memcpy(q_tip, out.orientation, sizeof q_tip);

  tsk_bridge_config bc;
  tsk_bridge* b = NULL;
  CHECK(tsk_bridge_config_default(&bc) == TSK_OK);
  CHECK(tsk_bridge_new(&bc, p0, q_tip, &b) == TSK_OK);
  const double goal[3] = {p0[0] - n[0] * 0.0105, p0[1] - n[1] * 0.0105, p0[2] - n[2] * 0.0105};
  CHECK(tsk_bridge_set_target(b, goal, q_tip) == TSK_OK);
  tsk_reference ref;
  double max_f = 0.0, tail = 0.0;
  int ok = 1;
  for (int k = 0; k < 4500; ++k) {
    if (k == 1500) {
      in.mode = 1;
      for (int i = 0; i < 3; ++i) in.desired_wrench[i] = -10.0 * n[i];
    }
    ok &= tsk_bridge_step(b, 1e-3, &ref) == TSK_OK;
    ok &= tsk_simulator_state(s, in.q, in.dq, &in.time, in.wrench_ext) == TSK_OK;
    memcpy(in.target_position, ref.position, sizeof ref.position);
    memcpy(in.target_orientation, ref.orientation, sizeof ref.orientation);
    memcpy(in.target_velocity, ref.velocity, sizeof ref.velocity);
    memcpy(in.target_acceleration, ref.acceleration, sizeof ref.acceleration);
    in.target_time = in.time;
    ok &= tsk_controller_step(c, &in, &out) == TSK_OK && out.status == 0;
    ok &= tsk_simulator_step(s, out.tau, 7) == TSK_OK;
    if (k >= 1500) {
      double w[6];
      tsk_simulator_state(s, NULL, NULL, NULL, w);
      const double f = w[0] * n[0] + w[1] * n[1] + w[2] * n[2];
      max_f = fmax(max_f, f);
      if (k >= 3500) tail += fabs(f - 10.0) / 1000.0;
    }
  }
  CHECK(ok);
  /* in-plane error along the task x, y axes (rfᵀ·e) */
  const double* e = out.pose_error;
  const double ex = rf[0] * e[0] + rf[1] * e[1] + rf[2] * e[2], ey = rf[3] * e[0] + rf[4] * e[1] + rf[5] * e[2];
  printf("sloped plane: overshoot %.3f N, steady |error| %.2e N, in-plane %.2e m\n", max_f - 10.0, tail, sqrt(ex * ex + ey * ey));
  CHECK(max_f - 10.0 < 2.0 && max_f > 9.0);
  CHECK(tail < 0.5);
  CHECK(sqrt(ex * ex + ey * ey) < 2e-3);
  tsk_bridge_free(b);
  tsk_simulator_free(s);
  tsk_controller_free(c);
}

static void bridge_checks(void) {
  tsk_bridge_config bc;
  CHECK(tsk_bridge_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_config_default(&bc) == TSK_OK);
  CHECK(bc.max_velocity[0] == 0.5 && bc.max_acceleration[1] == 4.0 && bc.max_jerk[0] == 40.0);
  const double p[3] = {0.3, 0.0, 0.5}, p_nan[3] = {0.3, NAN, 0.5};
  const double q_zero[4] = {0, 0, 0, 0};
  tsk_bridge* b = (tsk_bridge*)0x1;
  CHECK(tsk_bridge_new(NULL, p, QUAT_ID, &b) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_new(&bc, NULL, QUAT_ID, &b) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_new(&bc, p, NULL, &b) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_new(&bc, p, QUAT_ID, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_new(&bc, p_nan, QUAT_ID, &b) == TSK_ERR_NON_FINITE);
  CHECK(tsk_bridge_new(&bc, p, q_zero, &b) == TSK_ERR_INVALID_PARAMETER);
  tsk_bridge_config bad = bc;
  bad.max_jerk[1] = 0.0;
  CHECK(tsk_bridge_new(&bad, p, QUAT_ID, &b) == TSK_ERR_CONFIG);
  bad = bc;
  bad.gain[0] = NAN;
  CHECK(tsk_bridge_new(&bad, p, QUAT_ID, &b) == TSK_ERR_CONFIG);
  CHECK(b == (tsk_bridge*)0x1);
  CHECK(tsk_bridge_new(&bc, p, QUAT_ID, &b) == TSK_OK);

  /* a 10 cm step along x and 90° about z: reached, without exceeding any limit */
  const double goal[3] = {0.4, 0.0, 0.5};
  const double qz90[4] = {cos(M_PI / 4), 0, 0, sin(M_PI / 4)};
  CHECK(tsk_bridge_set_target(NULL, goal, qz90) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_set_target(b, goal, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_set_target(b, p_nan, qz90) == TSK_ERR_NON_FINITE);
  uint64_t rejected = 0;
  CHECK(tsk_bridge_rejected(b, &rejected) == TSK_OK && rejected == 1);
  CHECK(tsk_bridge_rejected(NULL, &rejected) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_set_target(b, goal, qz90) == TSK_OK);
  tsk_reference r, prev;
  memset(&prev, 0, sizeof prev);
  CHECK(tsk_bridge_step(b, 0.0, &r) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_bridge_step(b, NAN, &r) == TSK_ERR_NON_FINITE);
  CHECK(tsk_bridge_step(NULL, 1e-3, &r) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bridge_step(b, 1e-3, NULL) == TSK_ERR_NULL_POINTER);
  double vmax = 0, amax = 0, jmax = 0, dx_max = 0;
  for (int k = 0; k < 3000; ++k) {
    CHECK(tsk_bridge_step(b, 1e-3, &r) == TSK_OK);
    vmax = fmax(vmax, norm3(r.velocity));
    amax = fmax(amax, norm3(r.acceleration));
    double da[3] = {r.acceleration[0] - prev.acceleration[0], r.acceleration[1] - prev.acceleration[1], r.acceleration[2] - prev.acceleration[2]};
    jmax = fmax(jmax, norm3(da) / 1e-3);
    dx_max = fmax(dx_max, r.position[0] - goal[0]);
    prev = r;
  }
  printf("bridge: v %.4f m/s, a %.4f m/s^2, j %.3f m/s^3, overshoot %.2e m\n", vmax, amax, jmax, dx_max);
  CHECK(vmax <= 0.5 + 1e-12 && amax <= 2.0 + 1e-12 && jmax <= 40.0 * (1 + 1e-9));
  CHECK(vmax > 0.1); /* it did move fast, not crawl */
  CHECK(fabs(r.position[0] - 0.4) < 1e-6 && fabs(r.position[2] - 0.5) < 1e-9);
  CHECK(fabs(fabs(r.orientation[0]) - cos(M_PI / 4)) < 1e-6 && fabs(fabs(r.orientation[3]) - sin(M_PI / 4)) < 1e-6);
  CHECK(dx_max < 1e-3); /* the feedback cascade overshoots a 10 cm step by < 1 % */
  tsk_bridge_free(b);
  tsk_bridge_free(NULL);
}

static void teleop_checks(void) {
  const double k[6] = {100, 100, 100, 10, 10, 10}, d[6] = {10, 10, 10, 1, 1, 1};
  const double xm[6] = {0.2, 0, 0, 0, 0, 0.1}, xr[6] = {0.05, 0.01, 0, 0, 0, 0}, vr[6] = {0.1, 0, 0, 0, 0, 0};
  const double bad6[6] = {0, 0, NAN, 0, 0, 0};
  double f[6] = {7, 7, 7, 7, 7, 7};
  CHECK(tsk_teleop_follower_force(NULL, d, 0.5, xm, xr, vr, f) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_follower_force(k, d, 0.5, xm, xr, vr, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_follower_force(k, d, NAN, xm, xr, vr, f) == TSK_ERR_NON_FINITE);
  CHECK(tsk_teleop_follower_force(k, d, 0.5, bad6, xr, vr, f) == TSK_ERR_NON_FINITE);
  CHECK(f[0] == 7.0);
  CHECK(tsk_teleop_follower_force(k, d, 0.5, xm, xr, vr, f) == TSK_OK);
  /* eq 3.18: 100·(0.5·0.2 − 0.05) − 10·0.1 = 4; 100·(0 − 0.01) = −1; 10·(0.5·0.1) = 0.5 */
  CHECK(fabs(f[0] - 4.0) < 1e-12 && fabs(f[1] + 1.0) < 1e-12 && f[2] == 0.0 && fabs(f[5] - 0.5) < 1e-12);
  const double fe[6] = {0, 0, 12, 0, 0, 0}, vm[6] = {0.2, 0, 0, 0, 0, 0};
  const double km[6] = {0.25, 0.25, 0.25, 0, 0, 0}, dm[6] = {2, 2, 2, 0, 0, 0};
  double u[6];
  CHECK(tsk_teleop_leader_feedback(km, dm, fe, NULL, u) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_leader_feedback(km, dm, bad6, vm, u) == TSK_ERR_NON_FINITE);
  CHECK(tsk_teleop_leader_feedback(km, dm, fe, vm, u) == TSK_OK);
  CHECK(fabs(u[2] - 3.0) < 1e-12 && fabs(u[0] + 0.4) < 1e-12 && u[1] == 0.0); /* eq 3.19, f_e = −f_ext: restoring (+z table force → +z on the stylus) */

  /* mapping: leader base turned 90° about z in the robot base, half-scale, with a clutch */
  const double rz90[9] = {0, 1, 0, -1, 0, 0, 0, 0, 1};
  const double skew[9] = {1, 0.1, 0, 0, 1, 0, 0, 0, 1};
  const double robot_p[3] = {0.4, 0.0, 0.3};
  tsk_teleop_mapping* m = (tsk_teleop_mapping*)0x1;
  CHECK(tsk_teleop_mapping_new(skew, 0.5, 1.0, robot_p, QUAT_ID, &m) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_teleop_mapping_new(rz90, 0.0, 1.0, robot_p, QUAT_ID, &m) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_teleop_mapping_new(rz90, 0.5, NAN, robot_p, QUAT_ID, &m) == TSK_ERR_NON_FINITE);
  CHECK(tsk_teleop_mapping_new(NULL, 0.5, 1.0, robot_p, QUAT_ID, &m) == TSK_ERR_NULL_POINTER);
  CHECK(m == (tsk_teleop_mapping*)0x1);
  CHECK(tsk_teleop_mapping_new(rz90, 0.5, 1.0, robot_p, QUAT_ID, &m) == TSK_OK);
  double tp[3], tq[4];
  bool engaged = true;
  const double l0[3] = {0.1, 0.2, 0.0}, l1[3] = {0.16, 0.2, 0.0}, l2[3] = {0.5, -0.3, 0.1}, l3[3] = {0.53, -0.3, 0.1};
  const double lnan[3] = {NAN, 0, 0};
  CHECK(tsk_teleop_mapping_update(m, l0, QUAT_ID, false, tp, tq) == TSK_OK); /* disengaged: holds */
  CHECK(tp[0] == 0.4 && tp[1] == 0.0 && tp[2] == 0.3);
  CHECK(tsk_teleop_mapping_engaged(m, &engaged) == TSK_OK && !engaged);
  CHECK(tsk_teleop_mapping_update(m, l0, QUAT_ID, true, tp, tq) == TSK_OK);
  CHECK(tsk_teleop_mapping_update(m, l1, QUAT_ID, true, tp, tq) == TSK_OK); /* +6 cm leader x → +3 cm robot y */
  CHECK(fabs(tp[0] - 0.4) < 1e-12 && fabs(tp[1] - 0.03) < 1e-12);
  double tp_before[3] = {tp[0], tp[1], tp[2]};
  CHECK(tsk_teleop_mapping_update(m, lnan, QUAT_ID, true, tp, tq) == TSK_ERR_NON_FINITE);
  CHECK(tp[1] == tp_before[1]);
  CHECK(tsk_teleop_mapping_update(m, l2, QUAT_ID, false, tp, tq) == TSK_OK); /* re-grip elsewhere */
  CHECK(tsk_teleop_mapping_update(m, l2, QUAT_ID, true, tp, tq) == TSK_OK);
  CHECK(fabs(tp[1] - 0.03) < 1e-12); /* no jump on re-engagement */
  CHECK(tsk_teleop_mapping_update(m, l3, QUAT_ID, true, tp, tq) == TSK_OK);
  CHECK(fabs(tp[1] - 0.045) < 1e-12 && fabs(tp[0] - 0.4) < 1e-12);
  CHECK(tsk_teleop_mapping_engaged(m, &engaged) == TSK_OK && engaged);
  CHECK(tsk_teleop_mapping_engaged(NULL, &engaged) == TSK_ERR_NULL_POINTER);
  /* a leader rotation of 30° about its x is 30° about the robot's y */
  const double qx30[4] = {cos(M_PI / 12), sin(M_PI / 12), 0, 0};
  CHECK(tsk_teleop_mapping_update(m, l3, qx30, true, tp, tq) == TSK_OK);
  CHECK(fabs(tq[0] - cos(M_PI / 12)) < 1e-12 && fabs(tq[2] - sin(M_PI / 12)) < 1e-12 && fabs(tq[1]) < 1e-12);
  tsk_teleop_mapping_free(m);
  tsk_teleop_mapping_free(NULL);

  /* SpaceMouse (eq 7.32): a 0.55 reading with a 0.05 dead-band at 0.1 m/s for 1 s → 5 cm */
  tsk_spacemouse_config mc;
  CHECK(tsk_spacemouse_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_spacemouse_config_default(&mc) == TSK_OK && mc.dead_band == 0.05 && mc.linear_scale == 0.1);
  tsk_spacemouse* sm = (tsk_spacemouse*)0x1;
  tsk_spacemouse_config badc = mc;
  badc.linear_scale = -1.0;
  CHECK(tsk_spacemouse_new(&badc, robot_p, QUAT_ID, &sm) == TSK_ERR_CONFIG);
  badc = mc;
  memcpy(badc.device_rotation, skew, sizeof skew);
  CHECK(tsk_spacemouse_new(&badc, robot_p, QUAT_ID, &sm) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_spacemouse_new(NULL, robot_p, QUAT_ID, &sm) == TSK_ERR_NULL_POINTER);
  CHECK(sm == (tsk_spacemouse*)0x1);
  memcpy(mc.device_rotation, IDENTITY3, sizeof IDENTITY3);
  CHECK(tsk_spacemouse_new(&mc, robot_p, QUAT_ID, &sm) == TSK_OK);
  const double twist[6] = {0.55, 0.03, NAN, 0, 0, 0};
  double sp[3], sq[4];
  CHECK(tsk_spacemouse_update(sm, twist, -1e-3, sp, sq) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_spacemouse_update(sm, twist, 1e-3, NULL, sq) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_spacemouse_update(sm, NULL, 1e-3, sp, sq) == TSK_ERR_NULL_POINTER);
  for (int k = 0; k < 1000; ++k) CHECK(tsk_spacemouse_update(sm, twist, 1e-3, sp, sq) == TSK_OK);
  CHECK(fabs(sp[0] - 0.45) < 1e-12 && sp[1] == 0.0 && sp[2] == 0.3 && sq[0] == 1.0);
  tsk_spacemouse_free(sm);
  tsk_spacemouse_free(NULL);
}

int main(void) {
  static const char* TWO =
      "<robot name='two'><link name='a'/><link name='b'><inertial><mass value='1'/>"
      "<inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial></link>"
      "<link name='c'><inertial><origin xyz='0.1 0 0'/><mass value='1'/>"
      "<inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial></link>"
      "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
      "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
      "<joint name='j2' type='continuous'><parent link='b'/><child link='c'/><origin xyz='0.3 0 0'/><axis xyz='0 1 0'/></joint>"
      "</robot>";
  tsk_model *panda = NULL, *two = NULL;
  CHECK(tsk_model_new_panda(&panda) == TSK_OK);
  CHECK(tsk_model_new_from_urdf_string(TWO, "c", NULL, NULL, 0, &two) == TSK_OK);
  config_checks(panda, two);
  limit_checks(panda);
  simulator_checks(panda);
  bridge_checks();
  teleop_checks();
  sloped_plane_closed_loop(panda);
  tsk_model_free(two);
  tsk_model_free(panda);
  return tsk_check_summary();
}
