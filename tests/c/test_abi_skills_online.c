/* C ABI test of skills online (issue 16):
 * - tsk_wrench_drive: a force profile drives the hybrid controller's desired wrench through one
 *   call per period (tsk_wrench_drive_step on the tsk_control_input), with the built-in simulated
 *   Panda pressing on a plane: the contact force follows the generating profile;
 * - tsk_online_correction: the thesis' multi-pass human correction with H applied online; a
 *   simulated operator wants a 3 cm bump in z, the correction shrinks pass by pass, H alone then
 *   follows the intended path, and the folded skill reproduces it.
 * Bad inputs (NULL, wrong sizes, NaN, a driven axis kept in position control, bad settings)
 * return the documented status. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsk_check.h"

#define DT 1e-3
static const double READY[7] = {0.0, -0.78539816339744830962, 0.0, -2.35619449019234492885, 0.0, 1.57079632679489661923, 0.78539816339744830962};

static double min_jerk(double s) {
  if (s < 0) s = 0;
  if (s > 1) s = 1;
  return s * s * s * (10 - 15 * s + 6 * s * s);
}

/* Desired wrench z [N] (negative = pressing down): 3 → 12 N with a 1.5 N ripple → 5 N over 4 s. */
static double profile(double t) {
  double up = 1 / (1 + exp(-(t - 0.8) * 6)), down = 1 / (1 + exp(-(t - 3.0) * 6));
  return -(3 + 9 * up * (1 - down) + 2 * down + 1.5 * sin(2 * M_PI * 0.8 * t) * up * (1 - down));
}

static void wrench_drive(void) {
  static double samples[4001];
  for (int i = 0; i <= 4000; ++i) samples[i] = profile(i * DT);
  tsk_model* panda = NULL;
  CHECK(tsk_model_new_panda(&panda) == TSK_OK);
  tsk_controller_config cfg;
  CHECK(tsk_controller_config_default(panda, &cfg) == TSK_OK);
  const tsk_bool sel[6] = {1, 1, 0, 1, 1, 1};
  memcpy(cfg.hybrid.position_axes, sel, sizeof sel);
  const size_t axis_z = 2, axis_x = 0, axis_bad = 6;
  tsk_wrench_drive* d = (tsk_wrench_drive*)0x1;
  /* bad inputs */
  CHECK(tsk_wrench_drive_new(samples, 4001, 1, DT, 60, &axis_x, sel, 0.0, &d) == TSK_ERR_SKILL_CONFIG); /* x is position-controlled */
  CHECK(tsk_wrench_drive_new(samples, 4001, 1, DT, 60, &axis_bad, sel, 0.0, &d) == TSK_ERR_SKILL_CONFIG);
  CHECK(tsk_wrench_drive_new(samples, 4001, 7, DT, 60, &axis_z, sel, 0.0, &d) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_wrench_drive_new(NULL, 4001, 1, DT, 60, &axis_z, sel, 0.0, &d) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_wrench_drive_new(samples, 4001, 1, NAN, 60, &axis_z, sel, 0.0, &d) == TSK_ERR_NON_FINITE);
  CHECK(tsk_wrench_drive_new(samples, 3, 1, DT, 60, &axis_z, sel, 0.0, &d) == TSK_ERR_SKILL_CONFIG);
  CHECK(d == (tsk_wrench_drive*)0x1);
  CHECK(tsk_wrench_drive_new(samples, 4001, 1, DT, 60, &axis_z, sel, 0.0, &d) == TSK_OK);
  CHECK(tsk_wrench_drive_step(d, NULL, NULL) == TSK_ERR_NULL_POINTER);
  const double lv[1] = {-3.0}, nan1[1] = {NAN};
  CHECK(tsk_wrench_drive_reset(d, lv, lv, 2) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_wrench_drive_reset(d, nan1, lv, 1) == TSK_ERR_NON_FINITE);

  tsk_controller* c = NULL;
  CHECK(tsk_controller_new(panda, &cfg, &c) == TSK_OK);
  tsk_simulator* probe = NULL;
  CHECK(tsk_simulator_new(panda, READY, 7, NAN, &probe) == TSK_OK);
  double tip[16];
  CHECK(tsk_simulator_tip_pose(probe, tip, 16) == TSK_OK);
  tsk_simulator_free(probe);
  const double p0[3] = {tip[12], tip[13], tip[14]};
  tsk_simulator* s = NULL;
  CHECK(tsk_simulator_new(panda, READY, 7, p0[2] - 0.01, &s) == TSK_OK);
  tsk_control_input in;
  memset(&in, 0, sizeof in);
  in.target_orientation[0] = 1.0;
  tsk_control_output out;
  double q[7], dq[7], time = 0.0, w[6];
  CHECK(tsk_simulator_state(s, q, dq, &time, w) == TSK_OK);
  memcpy(in.q, q, sizeof q);
  memcpy(in.target_position, p0, sizeof p0);
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  memcpy(in.target_orientation, out.orientation, sizeof out.orientation);
  double sum = 0.0, worst = 0.0, worst_cmd = 0.0;
  int n = 0;
  for (int k = 0; k < 1500 + 800 + 4500; ++k) {
    CHECK(tsk_simulator_state(s, q, dq, &time, w) == TSK_OK);
    in.time = time;
    in.target_time = time;
    memcpy(in.q, q, sizeof q);
    memcpy(in.dq, dq, sizeof dq);
    memcpy(in.wrench_ext, w, sizeof w);
    if (k < 1500) { /* impedance approach to 1 mm below the plane */
      in.target_position[2] = p0[2] - 0.011 * min_jerk(k * DT);
    } else if (k == 1500) { /* switch to hybrid at the profile's start level */
      in.mode = TSK_MODE_HYBRID;
      in.desired_wrench[2] = profile(0.0);
    } else if (k >= 2300) { /* the one call: the force skill writes S_d(t) */
      double sc = -1.0;
      CHECK(tsk_wrench_drive_step(d, &in, &sc) == TSK_OK);
      double t = (k - 2300 + 1) * DT;
      double e = fabs(in.desired_wrench[2] - profile(t < 4.0 ? t : 4.0));
      if (e > worst_cmd) worst_cmd = e;
      CHECK(in.desired_wrench[0] == 0.0 && in.desired_wrench[1] == 0.0 && sc > 0.0);
    }
    CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
    CHECK(tsk_simulator_step(s, out.tau, 7) == TSK_OK);
    if (k >= 2300 + 200) {
      double t = (k - 2300 + 1) * DT;
      CHECK(tsk_simulator_state(s, q, dq, &time, w) == TSK_OK);
      double e = fabs(-w[2] - profile(t < 4.0 ? t : 4.0));
      sum += e;
      if (e > worst) worst = e;
      ++n;
    }
  }
  printf("force skill -> hybrid (C): command max %.3f N, contact vs profile mean %.3f N, max %.3f N\n", worst_cmd, sum / n, worst);
  CHECK(worst_cmd < 0.1);
  CHECK(sum / n < 0.5 && worst < 1.5);
  tsk_wrench_drive_free(d);
  tsk_wrench_drive_free(NULL);
  tsk_simulator_free(s);
  tsk_controller_free(c);
  tsk_model_free(panda);
}

#define N_DEMO 2001
#define STEPS 2500
static double rows[N_DEMO * 8];
static double intended[STEPS][3];

static double bump(double t) { return (t >= 0.5 && t < 1.5) ? 0.03 * pow(sin(M_PI * (t - 0.5)), 2) : 0.0; }

static void online_correction(void) {
  for (int i = 0; i < N_DEMO; ++i) {
    double t = 2.0 * i / (N_DEMO - 1), m = min_jerk(t / 2.0), half = 0.5 * 0.6 * m;
    double* r = rows + 8 * i;
    r[0] = t;
    r[1] = 0.4 + 0.2 * m;
    r[2] = -0.2 + 0.3 * m;
    r[3] = 0.2 + 0.05 * m + 0.05 * sin(M_PI * m);
    r[4] = cos(half);
    r[5] = 0;
    r[6] = 0;
    r[7] = sin(half);
  }
  tsk_skill* skill = NULL;
  CHECK(tsk_skill_fit(rows, N_DEMO, 8, 0, "reach", &skill) == TSK_OK);
  tsk_skill_info info;
  CHECK(tsk_skill_get_info(skill, &info) == TSK_OK);
  tsk_dmp* dmp = NULL;
  tsk_dmp_output o;
  int32_t st;
  tsk_dmp_input fixed;
  memset(&fixed, 0, sizeof fixed);
  memcpy(fixed.goal, info.demo_goal, sizeof fixed.goal);
  CHECK(tsk_dmp_new(skill, DT, 0.0, info.demo_start, info.demo_goal, &dmp) == TSK_OK);
  for (int k = 0; k < STEPS; ++k) {
    CHECK(tsk_dmp_step_input(dmp, skill, &fixed, &o, &st) == TSK_OK);
    memcpy(intended[k], o.pose, 3 * sizeof(double));
    intended[k][2] += bump((k + 1) * DT);
  }
  tsk_dmp_free(dmp);

  tsk_online_correction_config cfg;
  CHECK(tsk_online_correction_config_default(&cfg) == TSK_OK);
  CHECK(cfg.max_fields == 64 && cfg.dof_mask == 0x3F);
  tsk_online_correction* oc = (tsk_online_correction*)0x1;
  tsk_online_correction_config bad = cfg;
  bad.dof_mask = 0x40;
  CHECK(tsk_online_correction_new(&bad, &oc) == TSK_ERR_INVALID_PARAMETER);
  bad = cfg;
  bad.max_fields = 0;
  CHECK(tsk_online_correction_new(&bad, &oc) == TSK_ERR_SKILL_CONFIG);
  bad = cfg;
  bad.metric = NAN;
  CHECK(tsk_online_correction_new(&bad, &oc) == TSK_ERR_NON_FINITE);
  CHECK(oc == (tsk_online_correction*)0x1);
  cfg.dof_mask = 0x04;
  cfg.stiffness = 400.0;
  cfg.damping = 40.0;
  CHECK(tsk_online_correction_new(&cfg, &oc) == TSK_OK);
  double h[6], dy[6], u[6] = {0};
  CHECK(tsk_online_correction_coupling(oc, NAN, h) == TSK_ERR_NON_FINITE);
  CHECK(tsk_online_correction_step(oc, u, 0.0, 0.0, info.alpha_z, DT, dy) == TSK_ERR_SKILL_CONFIG);
  CHECK(tsk_online_correction_set_mode(oc, 7) == TSK_ERR_INVALID_PARAMETER);

  double residual[6];
  for (int pass = 0; pass < 6; ++pass) {
    CHECK(tsk_dmp_new(skill, DT, 0.0, info.demo_start, info.demo_goal, &dmp) == TSK_OK);
    CHECK(tsk_dmp_get_output(dmp, &o) == TSK_OK);
    double last_r = intended[0][2] - o.pose[2], peak = 0.0;
    tsk_dmp_input di;
    memset(&di, 0, sizeof di);
    memcpy(di.goal, info.demo_goal, sizeof di.goal);
    for (int k = 0; k < STEPS; ++k) {
      double sc = o.canonical_time, tau = o.tau;
      CHECK(tsk_online_correction_coupling(oc, sc, di.coupling) == TSK_OK);
      CHECK(tsk_dmp_step_input(dmp, skill, &di, &o, &st) == TSK_OK);
      double r = intended[k][2] - o.pose[2];
      u[2] = cfg.stiffness * r + cfg.damping * (r - last_r) / DT;
      last_r = r;
      CHECK(tsk_online_correction_step(oc, u, sc, tau, info.alpha_z, DT, dy) == TSK_OK);
      if (fabs(dy[2]) > peak) peak = fabs(dy[2]);
    }
    CHECK(tsk_online_correction_end_pass(oc) == TSK_OK);
    residual[pass] = peak;
    tsk_dmp_free(dmp);
  }
  printf("multi-pass (C): operator correction per pass [mm]");
  for (int p = 0; p < 6; ++p) printf(" %.2f", residual[p] * 1e3);
  printf("\n");
  CHECK(residual[0] > 0.02);
  CHECK(residual[1] < 0.2 * residual[0] && residual[2] < 0.5 * residual[1]); /* shrinks pass by pass */
  for (int p = 3; p < 6; ++p) CHECK(residual[p] < 0.02 * residual[0]);       /* and stays small */
  tsk_online_correction_info oi;
  CHECK(tsk_online_correction_get_info(oc, &oi) == TSK_OK);
  CHECK(oi.passes == 6 && oi.refused == 0 && oi.applied_fields > 0 && oi.applied_fields <= 64 && oi.mode == 1);

  tsk_skill* corrected = NULL;
  CHECK(tsk_online_correction_fold(oc, skill, NULL, "reach_corrected", &corrected) == TSK_OK);
  CHECK(tsk_dmp_new(corrected, DT, 0.0, info.demo_start, info.demo_goal, &dmp) == TSK_OK);
  double folded = 0.0;
  for (int k = 0; k < STEPS; ++k) {
    CHECK(tsk_dmp_step_input(dmp, corrected, &fixed, &o, &st) == TSK_OK);
    double dx = o.pose[0] - intended[k][0], dyy = o.pose[1] - intended[k][1], dz = o.pose[2] - intended[k][2];
    double e = sqrt(dx * dx + dyy * dyy + dz * dz);
    if (e > folded) folded = e;
  }
  printf("folded skill vs intended (C): %.3f mm\n", folded * 1e3);
  CHECK(folded < 2e-3);
  CHECK(tsk_online_correction_set_mode(oc, 0) == TSK_OK);
  CHECK(tsk_online_correction_coupling(oc, 0.5, h) == TSK_OK && h[2] == 0.0);
  tsk_dmp_free(dmp);
  tsk_skill_free(corrected);
  tsk_online_correction_free(oc);
  tsk_online_correction_free(NULL);
  tsk_skill_free(skill);
}

int main(void) {
  wrench_drive();
  online_correction();
  return tsk_check_summary();
}
