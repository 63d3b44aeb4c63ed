/* C ABI contract test of the skills subsystem: learning options, DMP rollout controls,
 * sequencing, behaviour trees, the correction term, force DMPs, the skill library and the
 * coverage planner. Every export with bad inputs (NULL, wrong lengths, NaN, undeclared enum
 * values, corrupt files) returns the documented status and leaves its outputs untouched; the
 * good paths are checked against values derived by hand from the equations they implement
 * (canonical-system advance, steady states, exact RLS targets) or against each other. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tsk_check.h"

#define N_DEMO 1001
#define DUR 1.0

static double rows8[N_DEMO * 8];
static double rows_a[501 * 8];
static double rows_b[501 * 8];

static double min_jerk(double s) {
  if (s < 0) s = 0;
  if (s > 1) s = 1;
  return s * s * s * (10 - 15 * s + 6 * s * s);
}

/* A curved reach with a 60° turn about z over DUR seconds: rows t, x, y, z, qw, qx, qy, qz. */
static void make_demo(void) {
  for (int i = 0; i < N_DEMO; ++i) {
    double t = DUR * i / (N_DEMO - 1), s = min_jerk(t / DUR), half = 0.5 * (M_PI / 3) * s;
    double* r = rows8 + 8 * i;
    r[0] = t;
    r[1] = 0.4 + 0.25 * s;
    r[2] = -0.2 + 0.3 * s;
    r[3] = 0.3 + 0.1 * sin(M_PI * s);
    r[4] = cos(half);
    r[5] = 0;
    r[6] = 0;
    r[7] = sin(half);
  }
  /* the two halves, each with its own time starting at 0 (they share the middle sample) */
  memcpy(rows_a, rows8, sizeof rows_a);
  memcpy(rows_b, rows8 + 8 * 500, sizeof rows_b);
  for (int i = 0; i < 501; ++i) rows_b[8 * i] -= 0.5;
}

static double dist3(const double* a, const double* b) {
  return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

static int file_write(const char* path, const char* text, size_t n) {
  FILE* f = fopen(path, "wb");
  if (!f) return 0;
  size_t w = fwrite(text, 1, n, f);
  fclose(f);
  return w == n;
}

static char* file_read(const char* path, size_t* n) {
  FILE* f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long len = ftell(f);
  fseek(f, 0, SEEK_SET);
  char* buf = malloc((size_t)len + 1);
  *n = fread(buf, 1, (size_t)len, f);
  buf[*n] = 0;
  fclose(f);
  return buf;
}

static char last_error[512];
static const char* err(void) {
  last_error[0] = 0;
  tsk_last_error_message(last_error, sizeof last_error, NULL);
  return last_error;
}

/* Steps a fresh default rollout of `skill` from its demo start to its demo goal `n` times;
 * `poses` receives n × 7 doubles. Returns 1 on success. */
static int rollout(const tsk_skill* skill, int n, double* poses) {
  tsk_skill_info info;
  tsk_dmp* dmp = NULL;
  if (tsk_skill_get_info(skill, &info) != TSK_OK || tsk_dmp_new(skill, 1e-3, 0.0, info.demo_start, info.demo_goal, &dmp) != TSK_OK) return 0;
  double twist[6];
  int32_t st = 0;
  int ok = 1;
  for (int k = 0; k < n; ++k) ok &= tsk_dmp_step(dmp, skill, info.demo_goal, NULL, poses + 7 * k, twist, &st) == TSK_OK && st != TSK_DMP_NON_FINITE;
  tsk_dmp_free(dmp);
  return ok;
}

/* ---- behaviour-tree leaves: a scripted task recording the order of its calls ---- */
typedef struct {
  int passes;          /* completed passes (action 1 succeeded) */
  int ticks[4];        /* ticks per action */
  int log[64];         /* 100·kind + id of every call */
  int n_log;
  int garbage;         /* answer this instead, when non-zero */
} task_t;

static int32_t task_leaf(void* user, uint16_t id, tsk_bt_node_kind kind) {
  task_t* t = (task_t*)user;
  if (t->n_log < 64) t->log[t->n_log++] = 100 * (int)kind + id;
  if (t->garbage) return t->garbage;
  if (kind == TSK_BT_CONDITION) return t->passes >= 2 ? TSK_BT_SUCCESS : TSK_BT_FAILURE;
  if (++t->ticks[id] % 2 != 0) return TSK_BT_RUNNING;
  if (id == 1) ++t->passes;
  return TSK_BT_SUCCESS;
}

static int32_t running_condition(void* user, uint16_t id, tsk_bt_node_kind kind) {
  (void)user;
  (void)id;
  return kind == TSK_BT_CONDITION ? TSK_BT_RUNNING : TSK_BT_SUCCESS;
}

static tsk_bt_node node(tsk_bt_node_kind kind, uint16_t leaf, size_t first, size_t n) {
  tsk_bt_node nd;
  memset(&nd, 0, sizeof nd);
  nd.kind = kind;
  nd.leaf_id = leaf;
  nd.first_child = first;
  nd.n_children = n;
  return nd;
}

static void test_learning(tsk_skill** reach) {
  tsk_learn_config lc;
  CHECK(tsk_learn_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_learn_config_default(&lc) == TSK_OK);
  CHECK(lc.n_basis == 50 && lc.alpha_z == 60.0 && fabs(lc.alpha_x - log(100.0)) < 1e-15 && lc.scaling == TSK_SCALING_ROTATION_SCALE);
  CHECK(lc.cutoff_hz < 0 && lc.ridge == 1e-9 && lc.end_velocity == TSK_END_VELOCITY_AUTO);

  tsk_skill* const sentinel = (tsk_skill*)0x1;
  tsk_skill* s = sentinel;
  tsk_learn_config bad = lc;
  bad.scaling = (tsk_scaling)7;
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &bad, "x", &s) == TSK_ERR_INVALID_PARAMETER && s == sentinel);
  bad = lc;
  bad.end_velocity = (tsk_end_velocity)-1;
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &bad, "x", &s) == TSK_ERR_INVALID_PARAMETER && s == sentinel);
  bad = lc;
  bad.n_basis = 1;
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &bad, "x", &s) == TSK_ERR_SKILL_CONFIG && s == sentinel);
  CHECK(strstr(err(), "basis") != NULL);
  bad = lc;
  bad.alpha_z = NAN;
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &bad, "x", &s) == TSK_ERR_NON_FINITE && s == sentinel);
  bad = lc;
  bad.ridge = -1;
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &bad, "x", &s) == TSK_ERR_SKILL_CONFIG && s == sentinel);
  CHECK(strstr(err(), "ridge") != NULL);
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, NULL, "x", &s) == TSK_ERR_NULL_POINTER && s == sentinel);
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 5, &lc, "x", &s) == TSK_ERR_SIZE_MISMATCH && s == sentinel);
  CHECK(tsk_skill_fit_with_config(NULL, N_DEMO, 8, &lc, "x", &s) == TSK_ERR_NULL_POINTER && s == sentinel);
  CHECK(tsk_skill_fit_with_config(rows8, 3, 8, &lc, "x", &s) == TSK_ERR_SKILL_CONFIG && s == sentinel);
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &lc, NULL, &s) == TSK_ERR_NULL_POINTER && s == sentinel);

  /* tsk_skill_fit is tsk_skill_fit_with_config with the defaults (and n_basis) */
  CHECK(tsk_skill_fit(rows8, N_DEMO, 6, 30, "x", &s) == TSK_ERR_SIZE_MISMATCH && s == sentinel);
  CHECK(tsk_skill_fit(rows8, N_DEMO, 8, 30, NULL, &s) == TSK_ERR_NULL_POINTER && s == sentinel);
  CHECK(tsk_skill_fit(rows8, N_DEMO, 8, 30, "x", NULL) == TSK_ERR_NULL_POINTER);
  tsk_skill *plain = NULL, *configured = NULL;
  tsk_learn_config lc30 = lc;
  lc30.n_basis = 30;
  CHECK(tsk_skill_fit(rows8, N_DEMO, 8, 30, "plain", &plain) == TSK_OK);
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &lc30, "configured", &configured) == TSK_OK);
  static double r_plain[200 * 7], r_configured[200 * 7];
  CHECK(plain && configured && rollout(plain, 200, r_plain) && rollout(configured, 200, r_configured) &&
        memcmp(r_plain, r_configured, sizeof r_plain) == 0);
  tsk_skill_free(plain);
  tsk_skill_free(configured);

  /* good: 30 basis functions, diagonal scaling; the summary reports what was learned */
  lc.n_basis = 30;
  lc.scaling = TSK_SCALING_DIAGONAL;
  CHECK(tsk_skill_fit_with_config(rows8, N_DEMO, 8, &lc, "reach", reach) == TSK_OK);
  tsk_skill_info info, info_kept;
  memset(&info_kept, 0x5a, sizeof info_kept);
  info = info_kept;
  CHECK(tsk_skill_get_info(NULL, &info) == TSK_ERR_NULL_POINTER && memcmp(&info, &info_kept, sizeof info) == 0);
  CHECK(tsk_skill_get_info(*reach, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_skill_get_info(*reach, &info) == TSK_OK);
  CHECK(info.n_basis == 30 && fabs(info.duration - DUR) < 1e-12 && info.has_orientation && info.scaling == TSK_SCALING_DIAGONAL);
  /* start and goal are those of the smoothed demonstration: within a fraction of a millimetre */
  CHECK(info.alpha_z == 60.0 && dist3(info.demo_start, rows8 + 1) < 1e-3 && dist3(info.demo_goal, rows8 + 8 * (N_DEMO - 1) + 1) < 1e-3);
  CHECK(fabs(info.demo_goal[4]) < 1e-9 && fabs(info.demo_goal[3] - cos(M_PI / 6)) < 1e-3 && fabs(info.demo_goal[6] - sin(M_PI / 6)) < 1e-3);
  /* min-jerk ends at rest: no junction velocity */
  CHECK(fabs(info.demo_goal_velocity[0]) + fabs(info.demo_goal_velocity[1]) + fabs(info.demo_goal_velocity[2]) == 0.0);

  char name[8];
  size_t written = 0;
  memset(name, 'z', sizeof name);
  CHECK(tsk_skill_name(*reach, name, sizeof name, &written) == TSK_OK && strcmp(name, "reach") == 0 && written == 5);
  CHECK(tsk_skill_name(*reach, name, 3, &written) == TSK_OK && strcmp(name, "re") == 0 && written == 5);
  CHECK(tsk_skill_name(*reach, NULL, 3, &written) == TSK_ERR_NULL_POINTER);
  memset(name, 'z', sizeof name);
  CHECK(tsk_skill_name(*reach, name, 0, &written) == TSK_ERR_SIZE_MISMATCH && name[0] == 'z');
  CHECK(tsk_skill_name(NULL, name, 3, &written) == TSK_ERR_NULL_POINTER);
  /* length query: buf NULL, len 0 stores only the length (and needs somewhere to store it) */
  written = 0;
  CHECK(tsk_skill_name(*reach, NULL, 0, &written) == TSK_OK && written == 5);
  CHECK(tsk_skill_name(*reach, NULL, 0, NULL) == TSK_ERR_NULL_POINTER);
}

static void test_dmp(const tsk_skill* skill) {
  tsk_skill_info info;
  tsk_skill_get_info(skill, &info);
  tsk_dmp_config dc;
  CHECK(tsk_dmp_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dmp_config_default(&dc) == TSK_OK);
  CHECK(dc.dt == 1e-3 && dc.duration == 0.0 && dc.phase_stop_gain == 0.0 && dc.temporal_coupling_gain == 0.0);

  tsk_dmp* const sentinel = (tsk_dmp*)0x1;
  tsk_dmp* d = sentinel;
  tsk_dmp_config bad = dc;
  bad.dt = 0;
  CHECK(tsk_dmp_new_with_config(skill, &bad, info.demo_start, info.demo_goal, &d) == TSK_ERR_SKILL_CONFIG && d == sentinel);
  CHECK(strstr(err(), "dt") != NULL);
  bad.dt = NAN;
  CHECK(tsk_dmp_new_with_config(skill, &bad, info.demo_start, info.demo_goal, &d) == TSK_ERR_NON_FINITE && d == sentinel);
  bad = dc;
  bad.phase_stop_gain = -1;
  CHECK(tsk_dmp_new_with_config(skill, &bad, info.demo_start, info.demo_goal, &d) == TSK_ERR_SKILL_CONFIG && d == sentinel);
  bad = dc;
  bad.temporal_coupling_gain = -2;
  CHECK(tsk_dmp_new_with_config(skill, &bad, info.demo_start, info.demo_goal, &d) == TSK_ERR_SKILL_CONFIG && d == sentinel);
  CHECK(tsk_dmp_new_with_config(skill, NULL, info.demo_start, info.demo_goal, &d) == TSK_ERR_NULL_POINTER && d == sentinel);
  CHECK(tsk_dmp_new_with_config(NULL, &dc, info.demo_start, info.demo_goal, &d) == TSK_ERR_NULL_POINTER && d == sentinel);
  CHECK(tsk_dmp_new_with_config(skill, &dc, NULL, info.demo_goal, &d) == TSK_ERR_NULL_POINTER && d == sentinel);
  double twisted[7];
  memcpy(twisted, info.demo_start, sizeof twisted);
  twisted[3] = 2.0; /* not a unit quaternion */
  CHECK(tsk_dmp_new_with_config(skill, &dc, twisted, info.demo_goal, &d) == TSK_ERR_SKILL_CONFIG && d == sentinel);
  /* negative durations and a period longer than the motion are refused (as in the CLI) */
  CHECK(tsk_dmp_new(skill, 1e-3, -2.0, info.demo_start, info.demo_goal, &d) == TSK_ERR_SKILL_CONFIG && d == sentinel);
  CHECK(tsk_dmp_new(skill, 10.0, 0.0, info.demo_start, info.demo_goal, &d) == TSK_ERR_SKILL_CONFIG && d == sentinel);
  {
    tsk_dmp_config neg = dc;
    neg.duration = -1.0;
    CHECK(tsk_dmp_new_with_config(skill, &neg, info.demo_start, info.demo_goal, &d) == TSK_ERR_SKILL_CONFIG && d == sentinel);
  }

  /* the full input with a fixed goal reproduces tsk_dmp_step bit for bit */
  tsk_dmp *a = NULL, *b = NULL;
  CHECK(tsk_dmp_new_with_config(skill, &dc, info.demo_start, info.demo_goal, &a) == TSK_OK);
  CHECK(tsk_dmp_new(skill, 1e-3, 0.0, info.demo_start, info.demo_goal, &b) == TSK_OK);
  tsk_dmp_input in;
  memset(&in, 0, sizeof in);
  memcpy(in.goal, info.demo_goal, sizeof in.goal);
  tsk_dmp_output o, kept;
  CHECK(tsk_dmp_get_output(a, &o) == TSK_OK && memcmp(o.pose, info.demo_start, sizeof o.pose) == 0 && o.phase == 1.0 && o.canonical_time == 0.0 && o.tau == DUR);
  int32_t st = 9, st_b = 9, same = 1, first_finished = -1;
  double pose[7], twist[6];
  for (int k = 1; k <= 1000; ++k) {
    CHECK(tsk_dmp_step_input(a, skill, &in, &o, &st) == TSK_OK);
    tsk_dmp_step(b, skill, info.demo_goal, NULL, pose, twist, &st_b);
    same &= memcmp(pose, o.pose, sizeof pose) == 0 && memcmp(twist, o.twist, sizeof twist) == 0 && st == st_b;
    if (st == TSK_DMP_FINISHED && first_finished < 0) first_finished = k;
  }
  CHECK(same);
  /* s advances by dt/τ per step: 1000 steps of 1 ms at τ = 1 s end the demonstrated duration,
   * where the phase is exp(−α_x) = 1 % */
  CHECK(fabs(o.canonical_time - 1.0) < 1e-9 && fabs(o.phase - 0.01) < 1e-9 && (first_finished == 1000 || first_finished == 1001 || first_finished == 999));
  CHECK(dist3(o.pose, info.demo_goal) < 1e-3);

  /* NULLs and NaN: status -1 (or the NULL status), state and output untouched */
  memset(&kept, 0x77, sizeof kept);
  o = kept;
  tsk_dmp_input nan_in = in;
  nan_in.tracking_error = NAN;
  st = 5;
  CHECK(tsk_dmp_step_input(a, skill, &nan_in, &o, &st) == TSK_OK && st == TSK_DMP_NON_FINITE && memcmp(&o, &kept, sizeof o) == 0);
  nan_in = in;
  nan_in.coupling[4] = INFINITY;
  CHECK(tsk_dmp_step_input(a, skill, &nan_in, &o, &st) == TSK_OK && st == TSK_DMP_NON_FINITE && memcmp(&o, &kept, sizeof o) == 0);
  CHECK(tsk_dmp_step_input(a, skill, NULL, &o, &st) == TSK_ERR_NULL_POINTER && memcmp(&o, &kept, sizeof o) == 0);
  CHECK(tsk_dmp_step_input(a, NULL, &in, &o, &st) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dmp_step_input(a, skill, &in, NULL, &st) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dmp_step_input(a, skill, &in, &o, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dmp_get_output(NULL, &o) == TSK_ERR_NULL_POINTER && tsk_dmp_get_output(a, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dmp_get_output(a, &o) == TSK_OK && fabs(o.canonical_time - 1.0) < 1e-9); /* nothing advanced */

  /* full pose: a NULL or zero goal angular velocity is tsk_dmp_step_input bit for bit; a non-finite
   * or absurd rate is refused (status −1, output untouched); a rate turns the reference with the goal */
  {
    tsk_dmp *f = NULL, *g = NULL;
    CHECK(tsk_dmp_new_with_config(skill, &dc, info.demo_start, info.demo_goal, &f) == TSK_OK);
    CHECK(tsk_dmp_new_with_config(skill, &dc, info.demo_start, info.demo_goal, &g) == TSK_OK);
    const double zero3[3] = {0, 0, 0};
    tsk_dmp_output of, og;
    int32_t sf = 9, sg = 9, equal = 1;
    for (int k = 0; k < 300; ++k) {
      CHECK(tsk_dmp_step_full_pose(f, skill, &in, k % 2 ? NULL : zero3, &of, &sf) == TSK_OK);
      CHECK(tsk_dmp_step_input(g, skill, &in, &og, &sg) == TSK_OK);
      equal &= memcmp(&of, &og, sizeof of) == 0 && sf == sg;
    }
    CHECK(equal);
    const double nan_w[3] = {0, NAN, 0}, huge_w[3] = {0, 0, 1e7};
    tsk_dmp_output untouched;
    memset(&untouched, 0x55, sizeof untouched);
    of = untouched;
    CHECK(tsk_dmp_step_full_pose(f, skill, &in, nan_w, &of, &sf) == TSK_OK && sf == TSK_DMP_NON_FINITE && memcmp(&of, &untouched, sizeof of) == 0);
    CHECK(tsk_dmp_step_full_pose(f, skill, &in, huge_w, &of, &sf) == TSK_OK && sf == TSK_DMP_NON_FINITE && memcmp(&of, &untouched, sizeof of) == 0);
    CHECK(tsk_dmp_step_full_pose(NULL, skill, &in, zero3, &of, &sf) == TSK_ERR_NULL_POINTER);
    CHECK(tsk_dmp_step_full_pose(f, skill, NULL, zero3, &of, &sf) == TSK_ERR_NULL_POINTER);
    /* a goal turning about z at 0.2 rad/s past the demonstrated end: the reference's angular
     * velocity settles on the goal's (the goal quaternion is integrated here, exactly) */
    const double wz = 0.2;
    tsk_dmp_input mv = in;
    const double w_g[3] = {0, 0, wz};
    for (int k = 0; k < 3000; ++k) {
      double h = 0.5 * wz * (k * 1e-3), c = cos(h), sn = sin(h);
      const double *q = info.demo_goal + 3; /* q_g(t) = exp(ω t / 2) ⊗ q_g(0), ω along z */
      mv.goal[3] = c * q[0] - sn * q[3];
      mv.goal[4] = c * q[1] - sn * q[2];
      mv.goal[5] = c * q[2] + sn * q[1];
      mv.goal[6] = c * q[3] + sn * q[0];
      CHECK(tsk_dmp_step_full_pose(g, skill, &mv, w_g, &og, &sg) == TSK_OK && sg != TSK_DMP_NON_FINITE);
    }
    CHECK(fabs(og.twist[3]) < 1e-4 && fabs(og.twist[4]) < 1e-4 && fabs(og.twist[5] - wz) < 1e-4);
    tsk_dmp_free(f);
    tsk_dmp_free(g);
  }

  /* a constant coupling c on z shifts the rest point by −c/(α_z β_z) = −c/900 (eq. 5.10 at rest) */
  in.coupling[2] = 9.0;
  for (int k = 0; k < 4000; ++k) tsk_dmp_step_input(a, skill, &in, &o, &st);
  CHECK(st == TSK_DMP_FINISHED && fabs(o.pose[2] - (info.demo_goal[2] - 0.01)) < 1e-6 && fabs(o.pose[0] - info.demo_goal[0]) < 1e-6);
  in.coupling[2] = 0.0;

  /* reset: bad inputs leave the state alone; a start velocity carries into the first step */
  double v0[3] = {0.1, 0.0, 0.0};
  CHECK(tsk_dmp_reset(a, skill, NULL, v0, NULL, info.demo_goal) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dmp_reset(NULL, skill, info.demo_start, v0, NULL, info.demo_goal) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dmp_reset(a, skill, info.demo_start, v0, NULL, twisted) == TSK_ERR_SKILL_CONFIG);
  double nan3[3] = {0, NAN, 0};
  CHECK(tsk_dmp_reset(a, skill, info.demo_start, nan3, NULL, info.demo_goal) == TSK_ERR_NON_FINITE);
  CHECK(tsk_dmp_get_output(a, &o) == TSK_OK && o.canonical_time > 1.0); /* unchanged */
  CHECK(tsk_dmp_reset(a, skill, info.demo_start, NULL, NULL, info.demo_goal) == TSK_OK);
  CHECK(tsk_dmp_step_input(a, skill, &in, &o, &st) == TSK_OK && st == TSK_DMP_RUNNING);
  double v_from_rest = o.twist[0];
  CHECK(tsk_dmp_reset(a, skill, info.demo_start, v0, NULL, info.demo_goal) == TSK_OK);
  CHECK(tsk_dmp_get_output(a, &o) == TSK_OK && o.canonical_time == 0.0 && o.phase == 1.0 && o.twist[0] == 0.1);
  /* over one period the carried velocity decays only by the damping, ≈ 1 − α_z·dt/τ = 0.94 */
  CHECK(tsk_dmp_step_input(a, skill, &in, &o, &st) == TSK_OK && st == TSK_DMP_RUNNING);
  CHECK(o.twist[0] - v_from_rest > 0.09 && o.twist[0] - v_from_rest < 0.1);

  /* online duration: τ doubles, each step then advances s by dt/τ = 5e-4 */
  CHECK(tsk_dmp_reset(a, skill, info.demo_start, NULL, NULL, info.demo_goal) == TSK_OK);
  CHECK(tsk_dmp_set_duration(a, 2.0) == TSK_OK);
  CHECK(tsk_dmp_set_duration(a, 0.0) == TSK_ERR_SKILL_CONFIG && tsk_dmp_set_duration(a, -1.0) == TSK_ERR_SKILL_CONFIG);
  CHECK(tsk_dmp_set_duration(a, NAN) == TSK_ERR_NON_FINITE && tsk_dmp_set_duration(NULL, 1.0) == TSK_ERR_NULL_POINTER);
  for (int k = 0; k < 100; ++k) tsk_dmp_step_input(a, skill, &in, &o, &st);
  CHECK(o.tau == 2.0 && fabs(o.canonical_time - 0.05) < 1e-12);
  /* ... and equals a rollout made with that duration */
  tsk_dmp_free(b);
  b = NULL;
  CHECK(tsk_dmp_new(skill, 1e-3, 2.0, info.demo_start, info.demo_goal, &b) == TSK_OK);
  for (int k = 0; k < 100; ++k) tsk_dmp_step(b, skill, info.demo_goal, NULL, pose, twist, &st_b);
  CHECK(memcmp(pose, o.pose, sizeof pose) == 0);

  /* phase stopping: Δs = dt/(τ(1 + α_e ε²)), α_e = 100, ε = 0.1 halves the advance */
  tsk_dmp* ps = NULL;
  dc.phase_stop_gain = 100.0;
  CHECK(tsk_dmp_new_with_config(skill, &dc, info.demo_start, info.demo_goal, &ps) == TSK_OK);
  in.tracking_error = 0.1;
  for (int k = 0; k < 100; ++k) tsk_dmp_step_input(ps, skill, &in, &o, &st);
  CHECK(fabs(o.canonical_time - 0.05) < 1e-12 && fabs(o.phase - exp(-log(100.0) * 0.05)) < 1e-12);

  tsk_dmp_free(ps);
  tsk_dmp_free(a);
  tsk_dmp_free(b);
}

/* Outputs may share memory with inputs (every input is read first); a rollout works only with
 * the skill handle it was made from. */
static void test_dmp_aliasing_and_identity(const tsk_skill* skill) {
  CHECK(TSK_DMP_RUNNING == 0 && TSK_DMP_FINISHED == 1 && TSK_DMP_NON_FINITE == -1);
  CHECK(TSK_SEQUENCE_RUNNING == 0 && TSK_SEQUENCE_FINISHED == 1 && TSK_SEQUENCE_NON_FINITE == -1);
  tsk_skill_info info;
  tsk_skill_get_info(skill, &info);
  tsk_dmp *a = NULL, *b = NULL;
  CHECK(tsk_dmp_new(skill, 1e-3, 0.0, info.demo_start, info.demo_goal, &a) == TSK_OK);
  CHECK(tsk_dmp_new(skill, 1e-3, 0.0, info.demo_start, info.demo_goal, &b) == TSK_OK);

  /* feedback through shared buffers: `a` gets its last reference pose back as the goal (goal ==
   * pose) and its last reference velocity as the goal velocity (goal_velocity == twist); `b` gets
   * copies of the same values in separate buffers. Both must agree bit for bit. */
  double fb_pose[7], fb_twist[6] = {0, 0, 0, 0, 0, 0};
  double goal_b[7], gv_b[3], pose_b[7], twist_b[6] = {0, 0, 0, 0, 0, 0};
  memcpy(fb_pose, info.demo_goal, sizeof fb_pose);
  memcpy(pose_b, info.demo_goal, sizeof pose_b);
  int32_t st_a = 9, st_b = 9;
  int same = 1, finite = 1;
  for (int k = 0; k < 400; ++k) {
    memcpy(goal_b, pose_b, sizeof goal_b);
    memcpy(gv_b, twist_b, sizeof gv_b);
    CHECK(tsk_dmp_step(a, skill, fb_pose, fb_twist, fb_pose, fb_twist, &st_a) == TSK_OK);
    CHECK(tsk_dmp_step(b, skill, goal_b, gv_b, pose_b, twist_b, &st_b) == TSK_OK);
    same &= memcmp(fb_pose, pose_b, sizeof pose_b) == 0 && memcmp(fb_twist, twist_b, sizeof twist_b) == 0 && st_a == st_b;
    finite &= st_a != TSK_DMP_NON_FINITE;
  }
  CHECK(same && finite && dist3(fb_pose, info.demo_start) > 1e-3); /* it moved */

  /* identity: a copy of the same skill (here out of a library) is another handle */
  tsk_library* lib = NULL;
  tsk_skill* copy = NULL;
  CHECK(tsk_library_new(&lib) == TSK_OK && tsk_library_insert(lib, skill, "same") == TSK_OK && tsk_library_get(lib, "same", &copy) == TSK_OK);
  tsk_library_free(lib);
  tsk_dmp_output before, o, kept;
  CHECK(tsk_dmp_get_output(a, &before) == TSK_OK);
  double pose[7], twist[6];
  for (int i = 0; i < 7; ++i) pose[i] = 5.0;
  for (int i = 0; i < 6; ++i) twist[i] = 6.0;
  int32_t st = 42;
  CHECK(tsk_dmp_step(a, copy, info.demo_goal, NULL, pose, twist, &st) == TSK_ERR_WRONG_MODEL && st == 42 && pose[0] == 5.0 && twist[5] == 6.0);
  tsk_dmp_input in;
  memset(&in, 0, sizeof in);
  memcpy(in.goal, info.demo_goal, sizeof in.goal);
  memset(&kept, 0x66, sizeof kept);
  o = kept;
  CHECK(tsk_dmp_step_input(a, copy, &in, &o, &st) == TSK_ERR_WRONG_MODEL && st == 42 && memcmp(&o, &kept, sizeof o) == 0);
  CHECK(tsk_dmp_reset(a, copy, info.demo_start, NULL, NULL, info.demo_goal) == TSK_ERR_WRONG_MODEL);
  CHECK(tsk_dmp_get_output(a, &o) == TSK_OK && memcmp(&o, &before, sizeof o) == 0); /* not stepped, not reset */
  CHECK(tsk_dmp_step_input(a, skill, &in, &o, &st) == TSK_OK && st != TSK_DMP_NON_FINITE); /* its own skill still works */
  /* a rollout of the copy works with the copy only; it equals a rollout of the original */
  tsk_dmp *c = NULL, *r = NULL;
  CHECK(tsk_dmp_new(copy, 1e-3, 0.0, info.demo_start, info.demo_goal, &c) == TSK_OK);
  CHECK(tsk_dmp_new(skill, 1e-3, 0.0, info.demo_start, info.demo_goal, &r) == TSK_OK);
  CHECK(tsk_dmp_step(c, skill, info.demo_goal, NULL, pose, twist, &st) == TSK_ERR_WRONG_MODEL);
  CHECK(tsk_dmp_step(c, copy, info.demo_goal, NULL, pose, twist, &st) == TSK_OK && st == TSK_DMP_RUNNING);
  CHECK(tsk_dmp_step_input(r, skill, &in, &o, &st) == TSK_OK && memcmp(o.pose, pose, sizeof pose) == 0);

  /* a fold is a new handle; the rollout it is folded on must be of the correction's skill */
  tsk_correction_config cc;
  tsk_correction_config_default(&cc);
  tsk_correction* corr = NULL;
  CHECK(tsk_correction_new(skill, &cc, &corr) == TSK_OK);
  tsk_skill* const sentinel = (tsk_skill*)0x1;
  tsk_skill* folded = sentinel;
  CHECK(tsk_correction_fold(corr, c, "x", &folded) == TSK_ERR_WRONG_MODEL && folded == sentinel);
  CHECK(tsk_correction_fold(corr, r, "x", &folded) == TSK_OK && folded != sentinel);
  CHECK(tsk_dmp_step(r, folded, info.demo_goal, NULL, pose, twist, &st) == TSK_ERR_WRONG_MODEL);
  tsk_skill_free(folded);
  tsk_correction_free(corr);
  tsk_dmp_free(r);
  tsk_dmp_free(c);
  tsk_skill_free(copy);
  tsk_dmp_free(a);
  tsk_dmp_free(b);
}

static void test_sequence(void) {
  tsk_learn_config lc;
  tsk_learn_config_default(&lc);
  lc.n_basis = 30;
  lc.end_velocity = TSK_END_VELOCITY_FROM_DEMO;
  tsk_skill *a = NULL, *b = NULL;
  CHECK(tsk_skill_fit_with_config(rows_a, 501, 8, &lc, "first", &a) == TSK_OK);
  lc.end_velocity = TSK_END_VELOCITY_AUTO;
  CHECK(tsk_skill_fit_with_config(rows_b, 501, 8, &lc, "second", &b) == TSK_OK);
  tsk_skill_info ia, ib;
  tsk_skill_get_info(a, &ia);
  tsk_skill_get_info(b, &ib);
  /* the first half ends at the fastest point of the reach: it keeps that velocity */
  CHECK(sqrt(ia.demo_goal_velocity[0] * ia.demo_goal_velocity[0] + ia.demo_goal_velocity[1] * ia.demo_goal_velocity[1]) > 0.5);

  const tsk_skill* skills[2] = {a, b};
  tsk_sequence_item items[2];
  items[0].skill = 0;
  memcpy(items[0].goal, ia.demo_goal, sizeof items[0].goal);
  items[1].skill = 1;
  memcpy(items[1].goal, ib.demo_goal, sizeof items[1].goal);
  tsk_dmp_config dc;
  tsk_dmp_config_default(&dc);

  tsk_sequence* const sentinel = (tsk_sequence*)0x1;
  tsk_sequence* seq = sentinel;
  CHECK(tsk_sequence_new(NULL, 2, items, 2, ia.demo_start, &dc, &seq) == TSK_ERR_NULL_POINTER && seq == sentinel);
  CHECK(tsk_sequence_new(skills, 2, NULL, 2, ia.demo_start, &dc, &seq) == TSK_ERR_NULL_POINTER && seq == sentinel);
  CHECK(tsk_sequence_new(skills, 2, items, 2, NULL, &dc, &seq) == TSK_ERR_NULL_POINTER && seq == sentinel);
  CHECK(tsk_sequence_new(skills, 2, items, 2, ia.demo_start, NULL, &seq) == TSK_ERR_NULL_POINTER && seq == sentinel);
  CHECK(tsk_sequence_new(skills, 2, items, 0, ia.demo_start, &dc, &seq) == TSK_ERR_SIZE_MISMATCH && seq == sentinel);
  const tsk_skill* with_null[2] = {a, NULL};
  CHECK(tsk_sequence_new(with_null, 2, items, 2, ia.demo_start, &dc, &seq) == TSK_ERR_NULL_POINTER && seq == sentinel);
  tsk_sequence_item bad_items[2] = {items[0], items[1]};
  bad_items[1].skill = 2;
  CHECK(tsk_sequence_new(skills, 2, bad_items, 2, ia.demo_start, &dc, &seq) == TSK_ERR_INVALID_PARAMETER && seq == sentinel);
  CHECK(strstr(err(), "item 1") != NULL);
  bad_items[1] = items[1];
  bad_items[1].goal[0] = NAN;
  CHECK(tsk_sequence_new(skills, 2, bad_items, 2, ia.demo_start, &dc, &seq) == TSK_ERR_NON_FINITE && seq == sentinel);
  bad_items[1] = items[1];
  bad_items[1].goal[3] = 0.5;
  CHECK(tsk_sequence_new(skills, 2, bad_items, 2, ia.demo_start, &dc, &seq) == TSK_ERR_SKILL_CONFIG && seq == sentinel);
  tsk_dmp_config bad_dc = dc;
  bad_dc.dt = -1;
  CHECK(tsk_sequence_new(skills, 2, items, 2, ia.demo_start, &bad_dc, &seq) == TSK_ERR_SKILL_CONFIG && seq == sentinel);

  CHECK(tsk_sequence_new(skills, 2, items, 2, ia.demo_start, &dc, &seq) == TSK_OK);
  /* the first item is the first skill's own rollout, bit for bit */
  tsk_dmp* ref = NULL;
  CHECK(tsk_dmp_new(a, 1e-3, 0.0, ia.demo_start, ia.demo_goal, &ref) == TSK_OK);
  tsk_dmp_output o, kept;
  int32_t st = 0, st_ref = 0;
  size_t current = 9, switched_at = 0, k = 0;
  int same = 1;
  double pose[7], twist[6], v_before[3] = {0, 0, 0}, v_after[3] = {0, 0, 0};
  for (k = 1; k <= 3000; ++k) {
    CHECK(tsk_sequence_step(seq, &o, &st, &current) == TSK_OK);
    if (current == 0) {
      tsk_dmp_step(ref, a, ia.demo_goal, NULL, pose, twist, &st_ref);
      same &= memcmp(pose, o.pose, sizeof pose) == 0;
    }
    if (current == 1 && switched_at == 0) {
      switched_at = k;
      memcpy(v_before, o.twist, sizeof v_before); /* the first item's last reference */
    }
    if (switched_at && k == switched_at + 1) memcpy(v_after, o.twist, sizeof v_after);
    if (st == TSK_SEQUENCE_FINISHED) break;
  }
  CHECK(same);
  CHECK(switched_at >= 500 && switched_at <= 502);
  CHECK(st == TSK_SEQUENCE_FINISHED && k >= 1000 && k <= 1003 && dist3(o.pose, ib.demo_goal) < 2e-3);
  /* continuity at the junction (eqs. 5.12–5.13): the first item arrives at its learned junction
   * velocity (> 0.5 m/s) and the second continues from it (a restart at rest would jump by the
   * whole speed); only the acceleration may change there */
  double speed = sqrt(v_before[0] * v_before[0] + v_before[1] * v_before[1] + v_before[2] * v_before[2]);
  CHECK(speed > 0.5 && dist3(v_before, ia.demo_goal_velocity) < 0.01 && dist3(v_after, v_before) < 0.02);
  size_t cur2 = 7;
  CHECK(tsk_sequence_current(seq, &cur2) == TSK_OK && cur2 == 1);
  CHECK(tsk_sequence_current(NULL, &cur2) == TSK_ERR_NULL_POINTER && tsk_sequence_current(seq, NULL) == TSK_ERR_NULL_POINTER);
  memset(&kept, 0x33, sizeof kept);
  o = kept;
  CHECK(tsk_sequence_step(seq, &o, NULL, NULL) == TSK_ERR_NULL_POINTER && memcmp(&o, &kept, sizeof o) == 0);
  CHECK(tsk_sequence_step(NULL, &o, &st, NULL) == TSK_ERR_NULL_POINTER);

  /* restart: back at item 0 and the same first step as the reference */
  double bad_start[7];
  memcpy(bad_start, ia.demo_start, sizeof bad_start);
  bad_start[2] = NAN;
  CHECK(tsk_sequence_restart(seq, bad_start) == TSK_ERR_NON_FINITE && tsk_sequence_current(seq, &cur2) == TSK_OK && cur2 == 1);
  CHECK(tsk_sequence_restart(seq, ia.demo_start) == TSK_OK && tsk_sequence_current(seq, &cur2) == TSK_OK && cur2 == 0);
  tsk_dmp_free(ref);
  ref = NULL;
  tsk_dmp_new(a, 1e-3, 0.0, ia.demo_start, ia.demo_goal, &ref);
  tsk_dmp_step(ref, a, ia.demo_goal, NULL, pose, twist, &st_ref);
  CHECK(tsk_sequence_step(seq, &o, &st, NULL) == TSK_OK && st == TSK_SEQUENCE_RUNNING && memcmp(pose, o.pose, sizeof pose) == 0);

  tsk_dmp_free(ref);
  tsk_sequence_free(seq);
  tsk_sequence_free(NULL);
  tsk_skill_free(a);
  tsk_skill_free(b);
}

static void test_behaviour_tree(void) {
  /* 0 RepeatUntil(1 Condition 0, 2 Sequence[3 Action 0, 4 Action 1]) */
  tsk_bt_node nodes[5] = {node(TSK_BT_REPEAT_UNTIL, 0, 0, 2), node(TSK_BT_CONDITION, 0, 0, 0), node(TSK_BT_SEQUENCE, 0, 2, 2),
                          node(TSK_BT_ACTION, 0, 0, 0), node(TSK_BT_ACTION, 1, 0, 0)};
  size_t children[4] = {1, 2, 3, 4};
  tsk_bt* const sentinel = (tsk_bt*)0x1;
  tsk_bt* tree = sentinel;
  CHECK(tsk_bt_new(NULL, 5, children, 4, 0, &tree) == TSK_ERR_NULL_POINTER && tree == sentinel);
  CHECK(tsk_bt_new(nodes, 5, NULL, 4, 0, &tree) == TSK_ERR_NULL_POINTER && tree == sentinel);
  CHECK(tsk_bt_new(nodes, 0, children, 4, 0, &tree) == TSK_ERR_SIZE_MISMATCH && tree == sentinel);
  CHECK(tsk_bt_new(nodes, 5, children, 4, 5, &tree) == TSK_ERR_INVALID_PARAMETER && tree == sentinel);
  tsk_bt_node bad[5];
  memcpy(bad, nodes, sizeof bad);
  bad[3].kind = (tsk_bt_node_kind)9;
  CHECK(tsk_bt_new(bad, 5, children, 4, 0, &tree) == TSK_ERR_INVALID_PARAMETER && tree == sentinel);
  CHECK(strstr(err(), "node 3") != NULL);
  memcpy(bad, nodes, sizeof bad);
  bad[2].first_child = 3; /* children 3..5 run past the 4 entries */
  CHECK(tsk_bt_new(bad, 5, children, 4, 0, &tree) == TSK_ERR_INVALID_PARAMETER && tree == sentinel);
  size_t bad_children[4] = {1, 2, 3, 7};
  CHECK(tsk_bt_new(nodes, 5, bad_children, 4, 0, &tree) == TSK_ERR_INVALID_PARAMETER && tree == sentinel);
  memcpy(bad, nodes, sizeof bad);
  bad[0].n_children = 1; /* repeat_until takes exactly [condition, body] */
  CHECK(tsk_bt_new(bad, 5, children, 4, 0, &tree) == TSK_ERR_SKILL_CONFIG && tree == sentinel);
  memcpy(bad, nodes, sizeof bad);
  bad[2].n_children = 0;
  CHECK(tsk_bt_new(bad, 5, children, 4, 0, &tree) == TSK_ERR_SKILL_CONFIG && tree == sentinel);
  memcpy(bad, nodes, sizeof bad);
  bad[3].n_children = 1; /* a leaf with a child */
  CHECK(tsk_bt_new(bad, 5, children, 4, 0, &tree) == TSK_ERR_SKILL_CONFIG && tree == sentinel);
  size_t cycle[4] = {1, 2, 3, 0};
  CHECK(tsk_bt_new(nodes, 5, cycle, 4, 0, &tree) == TSK_ERR_SKILL_CONFIG && tree == sentinel && strstr(err(), "ancestor") != NULL);
  size_t shared[4] = {1, 2, 3, 3};
  CHECK(tsk_bt_new(nodes, 5, shared, 4, 0, &tree) == TSK_ERR_SKILL_CONFIG && tree == sentinel && strstr(err(), "parent") != NULL);
  CHECK(tsk_bt_new(nodes, 5, children, 4, 2, &tree) == TSK_ERR_SKILL_CONFIG && tree == sentinel && strstr(err(), "reachable") != NULL);
  /* a chain of sequences ending in an action: TSK_BT_MAX_DEPTH levels build, one more does not */
  tsk_bt_node chain[TSK_BT_MAX_DEPTH + 1];
  size_t chain_children[TSK_BT_MAX_DEPTH];
  for (int len = TSK_BT_MAX_DEPTH; len <= TSK_BT_MAX_DEPTH + 1; ++len) {
    for (int i = 0; i < len - 1; ++i) {
      chain[i] = node(TSK_BT_SEQUENCE, 0, (size_t)i, 1);
      chain_children[i] = (size_t)i + 1;
    }
    chain[len - 1] = node(TSK_BT_ACTION, 0, 0, 0);
    tsk_bt* deep = NULL;
    tsk_status want = len == TSK_BT_MAX_DEPTH ? TSK_OK : TSK_ERR_SKILL_CONFIG;
    CHECK(tsk_bt_new(chain, (size_t)len, chain_children, (size_t)len - 1, 0, &deep) == want);
    tsk_bt_free(deep);
  }

  CHECK(tsk_bt_new(nodes, 5, children, 4, 0, &tree) == TSK_OK);
  size_t count = 0;
  CHECK(tsk_bt_node_count(tree, &count) == TSK_OK && count == 5 && tsk_bt_node_count(NULL, &count) == TSK_ERR_NULL_POINTER);

  task_t task;
  memset(&task, 0, sizeof task);
  tsk_bt_status r = TSK_BT_FAILURE;
  CHECK(tsk_bt_tick(tree, NULL, &task, &r) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bt_tick(NULL, task_leaf, &task, &r) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_bt_tick(tree, task_leaf, &task, NULL) == TSK_ERR_NULL_POINTER);
  /* each action takes two ticks: a pass is 3 ticks (action 1 starts on the tick action 0 ends) */
  int ticks = 0;
  r = TSK_BT_RUNNING;
  while (r == TSK_BT_RUNNING && ticks < 100) {
    CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_OK);
    ++ticks;
  }
  CHECK(r == TSK_BT_SUCCESS && ticks == 7 && task.passes == 2 && task.ticks[0] == 4 && task.ticks[1] == 4);
  /* the call order: condition, a0, a0 a1, a1 | condition, a0, a0 a1, a1 | condition */
  const int expected[] = {0, 100, 100, 101, 101, 0, 100, 100, 101, 101, 0};
  CHECK(task.n_log == 11 && memcmp(task.log, expected, sizeof expected) == 0);

  /* memory and reset: one tick into a pass, reset, the next tick starts at the condition */
  memset(&task, 0, sizeof task);
  CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_OK && r == TSK_BT_RUNNING);
  CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_OK && r == TSK_BT_RUNNING && task.n_log == 4); /* resumed in the body */
  CHECK(tsk_bt_reset(tree) == TSK_OK && tsk_bt_reset(NULL) == TSK_ERR_NULL_POINTER);
  task.n_log = 0;
  CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_OK && task.log[0] == 0);

  /* garbage answers: the tick fails, the result is untouched, the tree is reset */
  CHECK(tsk_bt_reset(tree) == TSK_OK);
  memset(&task, 0, sizeof task);
  tsk_bt_tick(tree, task_leaf, &task, &r);            /* now inside the body */
  task.garbage = 7;
  task.n_log = 0;
  r = TSK_BT_FAILURE;
  CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_ERR_BT_LEAF && r == TSK_BT_FAILURE && task.n_log == 1);
  CHECK(strstr(err(), "answered 7") != NULL);
  task.garbage = 0;
  task.n_log = 0;
  CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_OK && task.log[0] == 0); /* starts over */
  CHECK(tsk_bt_reset(tree) == TSK_OK);
  r = TSK_BT_SUCCESS;
  CHECK(tsk_bt_tick(tree, running_condition, NULL, &r) == TSK_ERR_BT_LEAF && r == TSK_BT_SUCCESS);
  tsk_bt_free(tree);

  /* a fallback tries its children in order until one succeeds */
  tsk_bt_node fb[3] = {node(TSK_BT_FALLBACK, 0, 0, 2), node(TSK_BT_CONDITION, 0, 0, 0), node(TSK_BT_ACTION, 1, 0, 0)};
  size_t fb_children[2] = {1, 2};
  tree = NULL;
  CHECK(tsk_bt_new(fb, 3, fb_children, 2, 0, &tree) == TSK_OK);
  memset(&task, 0, sizeof task);
  task.ticks[1] = 1; /* the action succeeds on its next tick */
  CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_OK && r == TSK_BT_SUCCESS && task.n_log == 2 && task.log[1] == 101);
  task.passes = 2; /* the condition now holds: the action is not asked */
  task.n_log = 0;
  CHECK(tsk_bt_tick(tree, task_leaf, &task, &r) == TSK_OK && r == TSK_BT_SUCCESS && task.n_log == 1);
  tsk_bt_free(tree);
  tsk_bt_free(NULL);
}

static void test_correction(const tsk_skill* skill) {
  tsk_skill_info info;
  tsk_skill_get_info(skill, &info);
  tsk_correction_config cc;
  CHECK(tsk_correction_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_correction_config_default(&cc) == TSK_OK);
  CHECK(cc.dof_mask == 0x3F && cc.forgetting == 0.999 && cc.p0 == 1e3 && cc.stiffness == 100.0 && cc.damping == 20.0);
  tsk_correction* const sentinel = (tsk_correction*)0x1;
  tsk_correction* c = sentinel;
  tsk_correction_config bad = cc;
  bad.dof_mask = 0x40;
  CHECK(tsk_correction_new(skill, &bad, &c) == TSK_ERR_INVALID_PARAMETER && c == sentinel);
  bad = cc;
  bad.forgetting = 0.0;
  CHECK(tsk_correction_new(skill, &bad, &c) == TSK_ERR_SKILL_CONFIG && c == sentinel && strstr(err(), "forgetting") != NULL);
  bad = cc;
  bad.p0 = NAN;
  CHECK(tsk_correction_new(skill, &bad, &c) == TSK_ERR_NON_FINITE && c == sentinel);
  bad = cc;
  bad.stiffness = 0.0;
  CHECK(tsk_correction_new(skill, &bad, &c) == TSK_ERR_SKILL_CONFIG && c == sentinel);
  CHECK(tsk_correction_new(NULL, &cc, &c) == TSK_ERR_NULL_POINTER && tsk_correction_new(skill, NULL, &c) == TSK_ERR_NULL_POINTER && c == sentinel);

  cc.dof_mask = 0x04; /* correct z only */
  CHECK(tsk_correction_new(skill, &cc, &c) == TSK_OK);
  tsk_correction_mode mode = TSK_CORRECTION_ACTIVE;
  CHECK(tsk_correction_get_mode(c, &mode) == TSK_OK && mode == TSK_CORRECTION_AUTONOMOUS);
  CHECK(tsk_correction_set_mode(c, 5) == TSK_ERR_INVALID_PARAMETER && tsk_correction_set_mode(NULL, 1) == TSK_ERR_NULL_POINTER);

  /* dynamics (eq. 5.22), semi-implicit Euler from rest: δÿ = u, δẏ = u·dt, δy = u·dt² */
  double u[6] = {1, 2, 3, 4, 5, 6}, h[6];
  tsk_correction_state s, kept;
  memset(&kept, 0x44, sizeof kept);
  s = kept;
  double u_nan[6] = {1, 2, NAN, 4, 5, 6};
  CHECK(tsk_correction_input(c, u_nan, 1e-3, &s) == TSK_ERR_NON_FINITE && memcmp(&s, &kept, sizeof s) == 0);
  CHECK(tsk_correction_input(c, u, 0.0, &s) == TSK_ERR_SKILL_CONFIG && memcmp(&s, &kept, sizeof s) == 0);
  CHECK(tsk_correction_input(c, NULL, 1e-3, &s) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_correction_input(c, u, 1e-3, &s) == TSK_OK);
  CHECK(s.accel[5] == 6.0 && fabs(s.rate[5] - 6e-3) < 1e-15 && fabs(s.offset[5] - 6e-6) < 1e-18);
  /* second step: δÿ = u − b δẏ − k δy */
  CHECK(tsk_correction_input(c, u, 1e-3, NULL) == TSK_OK);

  /* autonomous: H = 0 and updates are ignored */
  tsk_correction_state sample;
  memset(&sample, 0, sizeof sample);
  sample.offset[2] = 0.01; /* hold z 1 cm off the nominal path */
  CHECK(tsk_correction_update(c, 0.5, DUR, &sample) == TSK_OK);
  CHECK(tsk_correction_eval(c, 0.5, h) == TSK_OK && h[2] == 0.0);
  CHECK(tsk_correction_set_mode(c, TSK_CORRECTION_ACTIVE) == TSK_OK);
  CHECK(tsk_correction_eval(c, 0.5, h) == TSK_OK && h[2] == 0.0);

  /* bad samples change nothing */
  CHECK(tsk_correction_update(c, 1.5, DUR, &sample) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_correction_update(c, NAN, DUR, &sample) == TSK_ERR_NON_FINITE);
  CHECK(tsk_correction_update(c, 0.5, 0.0, &sample) == TSK_ERR_SKILL_CONFIG);
  CHECK(tsk_correction_update(c, 0.5, DUR, NULL) == TSK_ERR_NULL_POINTER);
  double h_kept[6] = {7, 7, 7, 7, 7, 7};
  memcpy(h, h_kept, sizeof h);
  CHECK(tsk_correction_eval(c, -0.1, h) == TSK_ERR_INVALID_PARAMETER && memcmp(h, h_kept, sizeof h) == 0);
  CHECK(tsk_correction_eval(c, 0.5, NULL) == TSK_ERR_NULL_POINTER);

  /* learn the constant offset over the whole phase range: the target forcing is
   * H = −α_z β_z δy = −900 · 0.01 = −9 (rate and acceleration zero); each basis function's
   * local model h ≈ w·x blends with its neighbours, which leaves ~1 % of approximation error */
  int updates_ok = 1;
  for (int rep = 0; rep < 3; ++rep)
    for (int k = 0; k <= 1000; ++k) updates_ok &= tsk_correction_update(c, exp(-log(100.0) * k / 1000.0), DUR, &sample) == TSK_OK;
  CHECK(updates_ok);
  CHECK(tsk_correction_eval(c, 0.5, h) == TSK_OK);
  CHECK(fabs(h[2] + 9.0) < 0.15 && h[0] == 0.0 && h[1] == 0.0 && h[3] == 0.0);
  CHECK(tsk_correction_eval(c, 0.05, h) == TSK_OK);
  CHECK(fabs(h[2] + 9.0) < 0.15);

  /* folding: the corrected skill's rollout runs 1 cm higher once the correction has settled */
  tsk_skill* const s_sentinel = (tsk_skill*)0x1;
  tsk_skill* folded = s_sentinel;
  CHECK(tsk_correction_fold(c, NULL, NULL, &folded) == TSK_ERR_NULL_POINTER && folded == s_sentinel);
  CHECK(tsk_correction_fold(NULL, NULL, "x", &folded) == TSK_ERR_NULL_POINTER && folded == s_sentinel);
  tsk_dmp* still = NULL; /* a rollout whose goal is its start: S = 0 cannot be inverted */
  CHECK(tsk_dmp_new(skill, 1e-3, 0.0, info.demo_start, info.demo_start, &still) == TSK_OK);
  CHECK(tsk_correction_fold(c, still, "x", &folded) == TSK_ERR_SKILL_CONFIG && folded == s_sentinel);
  tsk_dmp_free(still);
  CHECK(tsk_correction_fold(c, NULL, "reach_corrected", &folded) == TSK_OK);
  char name[32];
  CHECK(tsk_skill_name(folded, name, sizeof name, NULL) == TSK_OK && strcmp(name, "reach_corrected") == 0);
  static double p0[1000 * 7], p1[1000 * 7];
  CHECK(rollout(skill, 1000, p0) && rollout(folded, 1000, p1));
  double dz_mid = p1[7 * 500 + 2] - p0[7 * 500 + 2], dxy = fabs(p1[7 * 500] - p0[7 * 500]) + fabs(p1[7 * 500 + 1] - p0[7 * 500 + 1]);
  CHECK(fabs(dz_mid - 0.01) < 1e-3 && dxy < 1e-12);
  tsk_skill_free(folded);
  tsk_correction_free(c);
  tsk_correction_free(NULL);
}

static void test_force(void) {
  enum { N = 1001 };
  static double prof[N * 2];
  for (int i = 0; i < N; ++i) {
    double t = i * 1e-3;
    prof[2 * i] = -15.0 * min_jerk(t / 0.4) + 0.8 * sin(6 * t) * min_jerk(t / 0.4); /* press, with a ripple */
    prof[2 * i + 1] = 2.0 * min_jerk(t);
  }
  tsk_force_skill* const sentinel = (tsk_force_skill*)0x1;
  tsk_force_skill* fs = sentinel;
  CHECK(tsk_force_skill_fit(prof, N, 0, 1e-3, 40, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_SIZE_MISMATCH && fs == sentinel);
  CHECK(tsk_force_skill_fit(prof, N, 7, 1e-3, 40, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_SIZE_MISMATCH && fs == sentinel);
  CHECK(tsk_force_skill_fit(prof, 4, 2, 1e-3, 40, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_SKILL_CONFIG && fs == sentinel);
  CHECK(tsk_force_skill_fit(prof, N, 2, 0.0, 40, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_SKILL_CONFIG && fs == sentinel);
  CHECK(tsk_force_skill_fit(prof, N, 2, NAN, 40, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_NON_FINITE && fs == sentinel);
  CHECK(tsk_force_skill_fit(prof, N, 2, 1e-3, 1, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_SKILL_CONFIG && fs == sentinel);
  CHECK(tsk_force_skill_fit(prof, N, 2, 1e-3, 40, 5, &fs) == TSK_ERR_INVALID_PARAMETER && fs == sentinel);
  CHECK(tsk_force_skill_fit(NULL, N, 2, 1e-3, 40, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_NULL_POINTER && fs == sentinel);
  CHECK(tsk_force_skill_fit(prof, N, 2, 1e-3, 40, TSK_SCALING_IDENTITY, NULL) == TSK_ERR_NULL_POINTER);
  prof[10] = NAN;
  CHECK(tsk_force_skill_fit(prof, N, 2, 1e-3, 40, TSK_SCALING_IDENTITY, &fs) == TSK_ERR_NON_FINITE && fs == sentinel);
  prof[10] = -15.0 * min_jerk(5e-3 / 0.4) + 0.8 * sin(6 * 5e-3) * min_jerk(5e-3 / 0.4);

  CHECK(tsk_force_skill_fit(prof, N, 2, 1e-3, 40, TSK_SCALING_IDENTITY, &fs) == TSK_OK);
  tsk_force_skill_info fi;
  CHECK(tsk_force_skill_get_info(fs, &fi) == TSK_OK && tsk_force_skill_get_info(NULL, &fi) == TSK_ERR_NULL_POINTER);
  CHECK(fi.dims == 2 && fi.n_basis == 40 && fabs(fi.duration - 1.0) < 1e-12 && fi.scaling == TSK_SCALING_IDENTITY);
  CHECK(fabs(fi.demo_goal[1] - 2.0) < 1e-3 && fi.demo_goal[2] == 0.0 && fi.demo_start[5] == 0.0);

  tsk_force_dmp* const d_sentinel = (tsk_force_dmp*)0x1;
  tsk_force_dmp* fd = d_sentinel;
  CHECK(tsk_force_dmp_new(fs, 0.0, 0.0, &fd) == TSK_ERR_SKILL_CONFIG && fd == d_sentinel);
  CHECK(tsk_force_dmp_new(fs, NAN, 0.0, &fd) == TSK_ERR_NON_FINITE && fd == d_sentinel);
  CHECK(tsk_force_dmp_new(NULL, 1e-3, 0.0, &fd) == TSK_ERR_NULL_POINTER && fd == d_sentinel);
  CHECK(tsk_force_dmp_new(fs, 1e-3, 0.0, &fd) == TSK_OK);
  tsk_force_skill_free(fs); /* the rollout keeps the profile alive */

  double w[2] = {42, 42}, s = -1;
  CHECK(tsk_force_dmp_step(fd, w, 3, &s) == TSK_ERR_SIZE_MISMATCH && w[0] == 42 && s == -1);
  CHECK(tsk_force_dmp_step(fd, NULL, 2, &s) == TSK_ERR_NULL_POINTER && s == -1);
  CHECK(tsk_force_dmp_step(NULL, w, 2, &s) == TSK_ERR_NULL_POINTER);
  double max_err = 0;
  int steps_ok = 1;
  for (int i = 1; i < N; ++i) {
    steps_ok &= tsk_force_dmp_step(fd, w, 2, i == N - 1 ? &s : NULL) == TSK_OK;
    double e0 = fabs(w[0] - prof[2 * i]), e1 = fabs(w[1] - prof[2 * i + 1]);
    if (e0 > max_err) max_err = e0;
    if (e1 > max_err) max_err = e1;
  }
  CHECK(steps_ok && max_err < 0.1 && fabs(s - 1.0) < 1e-9);

  /* a new end level is reached: −5 N instead of the demo's */
  double start[2] = {0, 0}, goal[2] = {-5, 1}, nan_goal[2] = {NAN, 0};
  CHECK(tsk_force_dmp_reset(fd, start, nan_goal, 2) == TSK_ERR_NON_FINITE);
  CHECK(tsk_force_dmp_reset(fd, start, goal, 1) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_force_dmp_reset(fd, NULL, goal, 2) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_force_dmp_reset(fd, start, goal, 2) == TSK_OK);
  for (int i = 0; i < 2500; ++i) tsk_force_dmp_step(fd, w, 2, NULL);
  CHECK(fabs(w[0] + 5.0) < 1e-3 && fabs(w[1] - 1.0) < 1e-3);
  tsk_force_dmp_free(fd);
  tsk_force_dmp_free(NULL);
  tsk_force_skill_free(NULL);
}

static void test_library(const tsk_skill* reach) {
  /* per-process names: the shared, static and valgrind runs may execute at the same time */
  char path[64], bad_path[64];
  snprintf(path, sizeof path, "teleskill_test_skills_library_%ld.json", (long)getpid());
  snprintf(bad_path, sizeof bad_path, "teleskill_test_skills_library_bad_%ld.json", (long)getpid());
  tsk_library* const sentinel = (tsk_library*)0x1;
  tsk_library* lib = sentinel;
  CHECK(tsk_library_new(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_library_load("/nonexistent/library.json", &lib) == TSK_ERR_IO && lib == sentinel);
  CHECK(tsk_library_load(NULL, &lib) == TSK_ERR_NULL_POINTER && lib == sentinel);
  CHECK(tsk_library_new(&lib) == TSK_OK);
  size_t n = 9;
  CHECK(tsk_library_count(lib, &n) == TSK_OK && n == 0);
  CHECK(tsk_library_insert(lib, NULL, NULL) == TSK_ERR_NULL_POINTER && tsk_library_insert(NULL, reach, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_library_insert(lib, reach, "") == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_library_insert(lib, reach, NULL) == TSK_OK);
  CHECK(tsk_library_insert(lib, reach, "approach") == TSK_OK);
  CHECK(tsk_library_insert(lib, reach, "approach") == TSK_OK); /* replaces */
  CHECK(tsk_library_count(lib, &n) == TSK_OK && n == 2 && tsk_library_count(NULL, &n) == TSK_ERR_NULL_POINTER);
  char name[32];
  size_t written = 0;
  CHECK(tsk_library_name(lib, 0, name, sizeof name, &written) == TSK_OK && strcmp(name, "approach") == 0 && written == 8);
  CHECK(tsk_library_name(lib, 1, name, sizeof name, NULL) == TSK_OK && strcmp(name, "reach") == 0);
  strcpy(name, "kept");
  CHECK(tsk_library_name(lib, 2, name, sizeof name, &written) == TSK_ERR_INVALID_PARAMETER && strcmp(name, "kept") == 0);
  CHECK(tsk_library_name(lib, 0, NULL, 4, &written) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_library_name(lib, 0, name, 0, &written) == TSK_ERR_SIZE_MISMATCH);
  written = 0;
  CHECK(tsk_library_name(lib, 0, NULL, 0, &written) == TSK_OK && written == 8); /* length query */
  CHECK(tsk_library_name(lib, 0, NULL, 0, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_library_name(lib, 2, NULL, 0, &written) == TSK_ERR_INVALID_PARAMETER);

  tsk_skill* const s_sentinel = (tsk_skill*)0x1;
  tsk_skill* got = s_sentinel;
  CHECK(tsk_library_get(lib, "nope", &got) == TSK_ERR_SKILL_NOT_FOUND && got == s_sentinel && strstr(err(), "nope") != NULL);
  CHECK(tsk_library_get(lib, NULL, &got) == TSK_ERR_NULL_POINTER && got == s_sentinel);
  CHECK(tsk_library_get(lib, "approach", &got) == TSK_OK);
  CHECK(tsk_skill_name(got, name, sizeof name, NULL) == TSK_OK && strcmp(name, "approach") == 0);
  static double p0[300 * 7], p1[300 * 7];
  CHECK(rollout(reach, 300, p0) && rollout(got, 300, p1) && memcmp(p0, p1, sizeof p0) == 0);
  tsk_skill_free(got);

  /* save, reload: the same names and bit-identical rollouts */
  CHECK(tsk_library_save(NULL, path) == TSK_ERR_NULL_POINTER && tsk_library_save(lib, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_library_save(lib, "/nonexistent/dir/library.json") == TSK_ERR_IO);
  CHECK(tsk_library_save(lib, path) == TSK_OK);
  tsk_library* back = NULL;
  CHECK(tsk_library_load(path, &back) == TSK_OK && tsk_library_count(back, &n) == TSK_OK && n == 2);
  got = NULL;
  CHECK(tsk_library_get(back, "reach", &got) == TSK_OK && rollout(got, 300, p1) && memcmp(p0, p1, sizeof p0) == 0);
  tsk_skill_free(got);
  CHECK(tsk_library_remove(back, "approach") == TSK_OK && tsk_library_remove(back, "approach") == TSK_ERR_SKILL_NOT_FOUND);
  CHECK(tsk_library_remove(back, NULL) == TSK_ERR_NULL_POINTER && tsk_library_count(back, &n) == TSK_OK && n == 1);
  tsk_library_free(back);

  /* corrupt files: truncated, another version, another format, not JSON */
  size_t len = 0;
  char* text = file_read(path, &len);
  CHECK(text != NULL && len > 100);
  tsk_library* bad = sentinel;
  if (text) {
    CHECK(file_write(bad_path, text, len / 2));
    CHECK(tsk_library_load(bad_path, &bad) == TSK_ERR_SKILL_FILE && bad == sentinel && strstr(err(), "truncated") != NULL);
    char* v = strstr(text, "\"version\": 2");
    if (v) {
      v[11] = '7';
      CHECK(file_write(bad_path, text, len));
      CHECK(tsk_library_load(bad_path, &bad) == TSK_ERR_SKILL_FILE && bad == sentinel && strstr(err(), "newer") != NULL);
      v[11] = '2';
    }
    /* a skill inside the library from a future version */
    char* inner = strstr(text + (v ? (v - text) + 12 : 0), "\"version\": 2");
    CHECK(inner != NULL);
    if (inner) {
      inner[11] = '3';
      CHECK(file_write(bad_path, text, len));
      CHECK(tsk_library_load(bad_path, &bad) == TSK_ERR_SKILL_FILE && bad == sentinel && strstr(err(), "newer") != NULL);
    }
    free(text);
  }
  CHECK(tsk_skill_save(reach, bad_path) == TSK_OK); /* a single skill is not a library */
  CHECK(tsk_library_load(bad_path, &bad) == TSK_ERR_SKILL_FILE && bad == sentinel && strstr(err(), "teleskill-skill-library") != NULL);
  CHECK(file_write(bad_path, "not json at all", 15));
  CHECK(tsk_library_load(bad_path, &bad) == TSK_ERR_SKILL_FILE && bad == sentinel);
  remove(bad_path);
  remove(path);
  tsk_library_free(lib);
  tsk_library_free(NULL);
}

static void test_coverage(void) {
  /* thesis §7.5.5: a sloping board, 2 cm roller → 8 strips */
  const double v[12] = {0.36, -0.14, 0.38, 0.37, 0.01, 0.42, 0.50, 0.0, 0.42, 0.50, -0.18, 0.38};
  size_t n = 99;
  double normal[3] = {9, 9, 9};
  CHECK(tsk_coverage_plan(v, 0.02, 0.03, 0.01, NULL, 0, NULL, 0, normal, &n) == TSK_OK && n == 8);
  CHECK(fabs(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2] - 1) < 1e-12 && normal[2] > 0);
  double strips[8 * 14], trans[7 * 21];
  memset(strips, 0, sizeof strips);
  size_t n2 = 99;
  CHECK(tsk_coverage_plan(v, 0.02, 0.03, 0.01, strips, 14 * 7, NULL, 0, NULL, &n2) == TSK_ERR_SIZE_MISMATCH && n2 == 99 && strips[0] == 0);
  CHECK(tsk_coverage_plan(v, 0.02, 0.03, 0.01, strips, 14 * 8, trans, 21 * 6, NULL, &n2) == TSK_ERR_SIZE_MISMATCH && n2 == 99);
  CHECK(tsk_coverage_plan(v, 0.02, 0.03, 0.01, strips, 14 * 8, trans, 21 * 7, NULL, &n2) == TSK_OK && n2 == 8);
  int normal_ok = 1, spacing_ok = 1, alternate_ok = 1;
  for (int k = 0; k < 8; ++k) {
    const double* q = strips + 14 * k + 3;
    /* tool z axis = third column of R(q) points into the part */
    double zx = 2 * (q[1] * q[3] + q[0] * q[2]), zy = 2 * (q[2] * q[3] - q[0] * q[1]), zz = 1 - 2 * (q[1] * q[1] + q[2] * q[2]);
    normal_ok &= fabs(zx + normal[0]) < 1e-9 && fabs(zy + normal[1]) < 1e-9 && fabs(zz + normal[2]) < 1e-9;
    if (k > 0) spacing_ok &= dist3(strips + 14 * k, strips + 14 * (k - 1) + 7) <= 0.02 + 1e-9;
    if (k > 0) alternate_ok &= (strips[14 * k + 8] - strips[14 * k + 1]) * (strips[14 * (k - 1) + 8] - strips[14 * (k - 1) + 1]) < 0;
  }
  CHECK(normal_ok && spacing_ok && alternate_ok);
  /* a transition lifts by the clearance along the normal above the previous goal */
  int lift_ok = 1;
  for (int i = 0; i < 3; ++i) lift_ok &= fabs(trans[i] - (strips[7 + i] + 0.03 * normal[i])) < 1e-12;
  CHECK(lift_ok && memcmp(trans + 14, strips + 14, 7 * sizeof(double)) == 0);

  const double collinear[12] = {0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0};
  const double warped[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0.2, 0, 1, 0};
  n2 = 99;
  CHECK(tsk_coverage_plan(collinear, 0.1, 0.0, 0.01, NULL, 0, NULL, 0, NULL, &n2) == TSK_ERR_SKILL_GEOMETRY && n2 == 99);
  CHECK(tsk_coverage_plan(warped, 0.1, 0.0, 0.01, NULL, 0, NULL, 0, NULL, &n2) == TSK_ERR_SKILL_GEOMETRY && strstr(err(), "plane") != NULL);
  CHECK(tsk_coverage_plan(v, 0.0, 0.03, 0.01, NULL, 0, NULL, 0, NULL, &n2) == TSK_ERR_SKILL_CONFIG && n2 == 99);
  CHECK(tsk_coverage_plan(v, NAN, 0.03, 0.01, NULL, 0, NULL, 0, NULL, &n2) == TSK_ERR_NON_FINITE);
  CHECK(tsk_coverage_plan(NULL, 0.02, 0.03, 0.01, NULL, 0, NULL, 0, NULL, &n2) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_coverage_plan(v, 0.02, 0.03, 0.01, NULL, 0, NULL, 0, NULL, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_coverage_plan(v, 0.02, 0.03, 0.01, NULL, 14, NULL, 0, NULL, &n2) == TSK_ERR_NULL_POINTER && n2 == 99);

  /* the strip count is capped: a roller width far below the part's width is refused (the count
   * alone is computed without building the plan) instead of asking for an unbounded allocation */
  const double square[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  n2 = 99;
  CHECK(tsk_coverage_plan(square, 1.0 / (TSK_COVERAGE_MAX_STRIPS - 0.5), 0.0, 0.01, NULL, 0, NULL, 0, NULL, &n2) == TSK_OK && n2 == TSK_COVERAGE_MAX_STRIPS);
  const double tiny[4] = {1.0 / (TSK_COVERAGE_MAX_STRIPS + 10.0), 1e-12, 1e-300, 5e-324};
  for (int i = 0; i < 4; ++i) {
    n2 = 99;
    normal[0] = 9;
    CHECK(tsk_coverage_plan(square, tiny[i], 0.0, 0.01, NULL, 0, NULL, 0, normal, &n2) == TSK_ERR_SKILL_CONFIG && n2 == 99 && normal[0] == 9);
    CHECK(strstr(err(), "strips") != NULL);
    strips[0] = 0;
    CHECK(tsk_coverage_plan(square, tiny[i], 0.0, 0.01, strips, 14 * 8, NULL, 0, NULL, &n2) == TSK_ERR_SKILL_CONFIG && n2 == 99 && strips[0] == 0);
  }
}

int main(void) {
  CHECK(strcmp(tsk_status_str(TSK_ERR_SKILL_NOT_FOUND), "unknown status") != 0);
  CHECK(strcmp(tsk_status_str(TSK_ERR_BT_LEAF), "unknown status") != 0);
  CHECK(strcmp(tsk_status_str(TSK_ERR_SKILL_GEOMETRY), "unknown status") != 0);
  CHECK(strcmp(tsk_status_str(505), "unknown status") == 0);
  make_demo();
  tsk_skill* reach = NULL;
  test_learning(&reach);
  if (reach) {
    test_dmp(reach);
    test_dmp_aliasing_and_identity(reach);
    test_correction(reach);
    test_library(reach);
  }
  test_sequence();
  test_behaviour_tree();
  test_force();
  test_coverage();
  tsk_skill_free(reach);
  return tsk_check_summary();
}
