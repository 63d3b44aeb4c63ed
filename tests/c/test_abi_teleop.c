/* C ABI contract test, teleoperation: the 3-axis restoring feedback law, twist and wrench
 * mapping through a rotated leader base, 4×4 pose ↔ position + quaternion (against a
 * hand-computed 90° rotation), and the simulated bilateral rig: a 100 ms, jittered, lossy
 * link, the hand pressing the follower onto the wall — with the passivity layer the contact
 * settles (< 0.5 N oscillation) and the device force never exceeds 3.3 N; bad inputs give the
 * documented status with outputs untouched. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tsk_check.h"

static const double QUAT_ID[4] = {1, 0, 0, 0};

static void law_and_mapping_checks(void) {
  const double k[3] = {0.2, 0.2, 0.2}, d[3] = {1, 1, 1}, f[3] = {0, 0, 12}, v[3] = {0.5, 0, 0}, bad[3] = {NAN, 0, 0};
  double u[3] = {7, 7, 7};
  CHECK(tsk_teleop_leader_feedback3(NULL, d, f, v, u) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_leader_feedback3(k, d, bad, v, u) == TSK_ERR_NON_FINITE);
  CHECK(tsk_teleop_leader_feedback3(k, d, f, v, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(u[0] == 7.0);
  CHECK(tsk_teleop_leader_feedback3(k, d, f, v, u) == TSK_OK);
  /* the table pushes the follower up with 12 N: the stylus is pushed up with 2.4 N (restoring) */
  CHECK(fabs(u[2] - 2.4) < 1e-12 && fabs(u[0] + 0.5) < 1e-12 && u[1] == 0.0);

  /* leader base turned 90° about z: leader x = robot y */
  const double rz90[9] = {0, 1, 0, -1, 0, 0, 0, 0, 1};
  const double p0[3] = {0.4, 0, 0.5};
  tsk_teleop_mapping* m = NULL;
  CHECK(tsk_teleop_mapping_new(rz90, 0.5, 1.0, p0, QUAT_ID, &m) == TSK_OK);
  double tw[6] = {9, 9, 9, 9, 9, 9};
  const double lt[6] = {0.1, 0, 0, 0, 0, 0.2};
  CHECK(tsk_teleop_mapping_twist(m, lt, tw) == TSK_OK);
  CHECK(tw[0] == 0.0 && tw[1] == 0.0); /* released: no motion */
  double tp[3], tq[4];
  const double l0[3] = {0, 0, 0};
  CHECK(tsk_teleop_mapping_update(m, l0, QUAT_ID, 1, tp, tq) == TSK_OK);
  CHECK(tsk_teleop_mapping_twist(NULL, lt, tw) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_mapping_twist(m, lt, tw) == TSK_OK);
  CHECK(fabs(tw[0]) < 1e-15 && fabs(tw[1] - 0.05) < 1e-15 && fabs(tw[5] - 0.2) < 1e-15);
  const double w_robot[6] = {0, 3, 0, 0, 0, 1}, w_bad[6] = {0, INFINITY, 0, 0, 0, 0};
  double w_dev[6] = {0};
  CHECK(tsk_teleop_mapping_wrench_to_device(m, w_bad, w_dev) == TSK_ERR_NON_FINITE);
  CHECK(tsk_teleop_mapping_wrench_to_device(NULL, w_robot, w_dev) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_mapping_wrench_to_device(m, w_robot, w_dev) == TSK_OK);
  CHECK(fabs(w_dev[0] - 3.0) < 1e-15 && fabs(w_dev[1]) < 1e-15 && fabs(w_dev[5] - 1.0) < 1e-15); /* robot y = leader x */
  tsk_teleop_mapping_free(m);
}

static void pose_checks(void) {
  /* 90° about z, translation (1, 2, 3), column-major */
  const double t[16] = {0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1, 0, 1, 2, 3, 1};
  double p[3] = {0}, q[4] = {0};
  CHECK(tsk_pose_to_wxyz(NULL, p, q) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_pose_to_wxyz(t, p, NULL) == TSK_ERR_NULL_POINTER);
  double skew[16];
  memcpy(skew, t, sizeof t);
  skew[0] = 0.5;
  CHECK(tsk_pose_to_wxyz(skew, p, q) == TSK_ERR_NOT_A_TRANSFORM);
  CHECK(q[0] == 0.0);
  CHECK(tsk_pose_to_wxyz(t, p, q) == TSK_OK);
  CHECK(p[0] == 1.0 && p[1] == 2.0 && p[2] == 3.0);
  CHECK(fabs(q[0] - sqrt(0.5)) < 1e-15 && fabs(q[3] - sqrt(0.5)) < 1e-15 && q[1] == 0.0 && q[2] == 0.0);
  double back[16];
  const double zero_q[4] = {0, 0, 0, 0};
  CHECK(tsk_pose_from_wxyz(p, zero_q, back) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_pose_from_wxyz(p, q, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_pose_from_wxyz(p, q, back) == TSK_OK);
  double err = 0;
  for (int i = 0; i < 16; i++) err = fmax(err, fabs(back[i] - t[i]));
  CHECK(err < 1e-15);
}

static void rig_checks(void) {
  tsk_teleop_rig_config c;
  CHECK(tsk_teleop_rig_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_rig_config_default(&c) == TSK_OK);
  CHECK(c.max_force == 3.3 && c.force_scale == 0.2 && c.wall_stiffness == 2.0e4 && c.passivity);
  tsk_teleop_rig* rig = NULL;
  tsk_teleop_rig_config bad = c;
  bad.jitter = 1.5;
  CHECK(tsk_teleop_rig_new(&bad, &rig) == TSK_ERR_CONFIG && rig == NULL);
  bad = c;
  bad.round_trip = NAN;
  CHECK(tsk_teleop_rig_new(&bad, &rig) == TSK_ERR_CONFIG);
  CHECK(tsk_teleop_rig_new(NULL, &rig) == TSK_ERR_NULL_POINTER);
  c.round_trip = 0.1;
  c.jitter = 0.2;
  c.loss = 0.05;
  CHECK(tsk_teleop_rig_new(&c, &rig) == TSK_OK && rig);
  tsk_teleop_sample s;
  const double nan3[3] = {NAN, 0, 0}, zero3[3] = {0, 0, 0};
  CHECK(tsk_teleop_rig_step(rig, nan3, zero3, 1, &s) == TSK_ERR_NON_FINITE);
  CHECK(tsk_teleop_rig_step(rig, zero3, zero3, 1, NULL) == TSK_ERR_NULL_POINTER);
  double fpeak = 0, lo = 1e9, hi = -1e9;
  for (int k = 0; k < 5000; k++) {
    double t = k * 1e-3, sl = fmin(fmax(t - 0.2, 0.0), 1.0);
    double m = sl * sl * sl * (10 - 15 * sl + 6 * sl * sl);
    const double hand[3] = {0, 0, -0.0346 * m};
    if (tsk_teleop_rig_step(rig, hand, zero3, 1, &s) != TSK_OK) { CHECK(0); break; }
    fpeak = fmax(fpeak, sqrt(s.device_force[0] * s.device_force[0] + s.device_force[1] * s.device_force[1] + s.device_force[2] * s.device_force[2]));
    if (t > 3.5) { lo = fmin(lo, s.wrench[2]); hi = fmax(hi, s.wrench[2]); }
  }
  CHECK(fpeak <= 3.3 + 1e-12);
  CHECK(lo > 8.0 && (hi - lo) / 2 < 0.5); /* pressing ≈ 13 N, settled */
  CHECK(s.energy >= -2 * c.initial_energy);
  CHECK(s.follower_status == 0 && s.controller_status == 0);
  CHECK(s.device_force[2] > 0); /* restoring */
  tsk_teleop_rig_free(rig);
  tsk_teleop_rig_free(NULL);
}

int main(void) {
  law_and_mapping_checks();
  pose_checks();
  rig_checks();
  return tsk_check_summary();
}
