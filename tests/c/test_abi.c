/* C ABI contract test: every exported function with bad inputs (NULL, wrong lengths, NaN,
 * bad enums, wrong model) returns the documented status and leaves outputs untouched; the
 * good paths return the values Pinocchio gives for the same pose. Run under valgrind in CI. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "tsk_check.h"

static const double READY[7] = {0.0, -0.78539816339744830962, 0.0, -2.35619449019234492885, 0.0, 1.57079632679489661923, 0.78539816339744830962};
static const double ZERO7[7] = {0};

static int all_equal(const double* a, double v, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (a[i] != v) return 0;
  return 1;
}

static const char* MINI_URDF =
    "<robot name='two'><link name='a'/><link name='b'><inertial><mass value='1'/>"
    "<inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial></link>"
    "<link name='c'><inertial><origin xyz='0.1 0 0'/><mass value='1'/>"
    "<inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial></link>"
    "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
    "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
    "<joint name='j2' type='continuous'><parent link='b'/><child link='c'/><origin xyz='0.3 0 0'/><axis xyz='0 1 0'/></joint>"
    "</robot>";

int main(void) {
  /* version and status strings */
  CHECK(strcmp(tsk_version(), TELESKILL_VERSION_STRING) == 0);
  CHECK(strcmp(tsk_status_str(TSK_OK), "ok") == 0);
  CHECK(strcmp(tsk_status_str(12345), "unknown status") == 0);
  CHECK(strcmp(tsk_status_str(-1), "unknown status") == 0);
  CHECK(strlen(tsk_status_str(TSK_ERR_URDF)) > 0);
  char msg[256];
  size_t written = 0;
  CHECK(tsk_last_error_message(NULL, 10, &written) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_last_error_message(msg, 0, &written) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_last_error_message(NULL, 0, NULL) == TSK_ERR_NULL_POINTER);

  /* models: NULL and malformed inputs */
  tsk_model_free(NULL);
  tsk_dynamics_free(NULL);
  CHECK(tsk_model_new_panda(NULL) == TSK_ERR_NULL_POINTER);
  tsk_model* bad = (tsk_model*)0x1;
  CHECK(tsk_model_new_from_urdf_string("<robot", "x", NULL, NULL, 0, &bad) == TSK_ERR_URDF);
  CHECK(bad == (tsk_model*)0x1); /* untouched on failure */
  CHECK(tsk_last_error_message(msg, sizeof msg, &written) == TSK_OK);
  CHECK(strstr(msg, "document") != NULL && written == strlen(msg));
  CHECK(tsk_last_error_message(msg, 5, &written) == TSK_OK); /* truncation */
  CHECK(strlen(msg) == 4 && written > 4);
  size_t needed = 0;
  CHECK(tsk_last_error_message(NULL, 0, &needed) == TSK_OK && needed == written); /* length query */
  /* a call that succeeds clears the detail of the earlier failure */
  tsk_model* probe_model = NULL;
  CHECK(tsk_model_new_panda(&probe_model) == TSK_OK);
  CHECK(tsk_last_error_message(NULL, 0, &needed) == TSK_OK && needed == 0);
  /* a workspace refuses another model handle even of the same shape */
  {
    tsk_model* other = NULL;
    tsk_dynamics* dw = NULL;
    const double z7[7] = {0};
    CHECK(tsk_model_new_panda(&other) == TSK_OK && tsk_dynamics_new(probe_model, &dw) == TSK_OK);
    CHECK(tsk_dynamics_pipeline(dw, other, READY, 7, z7, 7) == TSK_ERR_WRONG_MODEL);
    CHECK(tsk_dynamics_pipeline(dw, probe_model, READY, 7, z7, 7) == TSK_OK);
    double t16[16];
    CHECK(tsk_dynamics_frame_pose(dw, other, 0, TSK_ROW_MAJOR, t16, 16) == TSK_ERR_WRONG_MODEL);
    /* only what the last successful call computed is readable, never a mix */
    double m49[49], tau7[7];
    const double qnan7[7] = {0, NAN, 0, -2, 0, 1.5, 0};
    tsk_dynamics* fresh = NULL;
    CHECK(tsk_dynamics_new(probe_model, &fresh) == TSK_OK);
    CHECK(tsk_dynamics_get(fresh, TSK_O_T_TIP, TSK_ROW_MAJOR, t16, 16) == TSK_ERR_NOT_COMPUTED);
    CHECK(tsk_dynamics_frame_pose(fresh, probe_model, 0, TSK_ROW_MAJOR, t16, 16) == TSK_ERR_NOT_COMPUTED);
    CHECK(tsk_dynamics_forward_kinematics(fresh, probe_model, READY, 7) == TSK_OK);
    CHECK(tsk_dynamics_get(fresh, TSK_O_T_TIP, TSK_ROW_MAJOR, t16, 16) == TSK_OK);
    CHECK(tsk_dynamics_get(fresh, TSK_MASS_MATRIX, TSK_ROW_MAJOR, m49, 49) == TSK_ERR_NOT_COMPUTED);
    CHECK(tsk_dynamics_get(fresh, TSK_TAU, TSK_ROW_MAJOR, tau7, 7) == TSK_ERR_NOT_COMPUTED);
    CHECK(tsk_dynamics_pipeline(fresh, probe_model, READY, 7, z7, 7) == TSK_OK);
    CHECK(tsk_dynamics_get(fresh, TSK_MASS_MATRIX, TSK_ROW_MAJOR, m49, 49) == TSK_OK);
    CHECK(tsk_dynamics_inverse_dynamics(fresh, probe_model, READY, z7, z7, 7) == TSK_OK);
    CHECK(tsk_dynamics_get(fresh, TSK_TAU, TSK_ROW_MAJOR, tau7, 7) == TSK_OK && fabs(tau7[3]) > 1.0);
    CHECK(tsk_dynamics_get(fresh, TSK_MASS_MATRIX, TSK_ROW_MAJOR, m49, 49) == TSK_ERR_NOT_COMPUTED);
    /* a call rejected for its arguments writes nothing: the earlier results stay readable */
    double tau_again[7];
    CHECK(tsk_dynamics_pipeline(fresh, probe_model, qnan7, 7, z7, 7) == TSK_ERR_NON_FINITE);
    CHECK(tsk_dynamics_pipeline(fresh, probe_model, READY, 6, z7, 7) == TSK_ERR_SIZE_MISMATCH);
    CHECK(tsk_dynamics_get(fresh, TSK_TAU, TSK_ROW_MAJOR, tau_again, 7) == TSK_OK && memcmp(tau_again, tau7, sizeof tau7) == 0);
    CHECK(tsk_dynamics_get(fresh, TSK_MASS_MATRIX, TSK_ROW_MAJOR, m49, 49) == TSK_ERR_NOT_COMPUTED);
    tsk_task_conditioning tc;
    CHECK(tsk_dynamics_conditioning(fresh, &tc) == TSK_ERR_NOT_COMPUTED);
    CHECK(strcmp(tsk_status_str(TSK_ERR_NOT_COMPUTED), "unknown status") != 0);
    tsk_dynamics_free(fresh);
    /* a "file" that never ends is refused, not read until memory runs out */
    tsk_model* zero_model = (tsk_model*)0x1;
    CHECK(tsk_model_new_from_urdf_file("/dev/zero", "c", NULL, NULL, 0, &zero_model) == TSK_ERR_IO && zero_model == (tsk_model*)0x1);
    tsk_dynamics_free(dw);
    tsk_model_free(other);
  }
  tsk_model_free(probe_model);
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, "nope", NULL, NULL, 0, &bad) == TSK_ERR_URDF);
  CHECK(tsk_model_new_from_urdf_string(NULL, "c", NULL, NULL, 0, &bad) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, NULL, NULL, NULL, 0, &bad) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, "c", NULL, NULL, 1, &bad) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, "\xff\xfe", NULL, NULL, 0, &bad) == TSK_ERR_INVALID_UTF8);
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, "c", NULL, NULL, 0, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_new_from_urdf_file("/nonexistent/teleskill.urdf", "c", NULL, NULL, 0, &bad) == TSK_ERR_IO);
  const char* lock_names[] = {"j2"};
  const double lock_nan[] = {NAN};
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, "c", lock_names, lock_nan, 1, &bad) == TSK_ERR_NON_FINITE);
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "j2") != NULL);
  CHECK(bad == (tsk_model*)0x1);

  tsk_model* mini = NULL;
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, "c", NULL, NULL, 0, &mini) == TSK_OK);
  size_t nq = 0;
  CHECK(tsk_model_nq(mini, &nq) == TSK_OK && nq == 2);
  CHECK(tsk_model_nq(NULL, &nq) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_nq(mini, NULL) == TSK_ERR_NULL_POINTER);
  const double lock_val[] = {0.5};
  tsk_model* locked = NULL;
  CHECK(tsk_model_new_from_urdf_string(MINI_URDF, "c", lock_names, lock_val, 1, &locked) == TSK_OK);
  CHECK(tsk_model_nq(locked, &nq) == TSK_OK && nq == 1);
  tsk_model_free(locked);

  tsk_model* panda = NULL;
  CHECK(tsk_model_new_panda(&panda) == TSK_OK);
  CHECK(tsk_model_nq(panda, &nq) == TSK_OK && nq == 7);
  double lo[7], hi[7];
  CHECK(tsk_model_position_limits(panda, lo, hi, 6) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_model_position_limits(panda, lo, NULL, 7) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_position_limits(panda, lo, hi, 7) == TSK_OK && fabs(hi[3] + 0.0698) < 1e-15);
  size_t frame = 999;
  CHECK(tsk_model_frame_index(panda, "no_such_frame", &frame) == TSK_ERR_MODEL && frame == 999);
  CHECK(tsk_model_frame_index(panda, NULL, &frame) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_frame_index(panda, "panda_link8", &frame) == TSK_OK);

  /* dynamics: NULLs, sizes, NaN, wrong model, bad enums */
  tsk_dynamics* dyn = NULL;
  CHECK(tsk_dynamics_new(NULL, &dyn) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dynamics_new(panda, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dynamics_new(panda, &dyn) == TSK_OK && dyn != NULL);
  CHECK(tsk_dynamics_pipeline(NULL, panda, READY, 7, ZERO7, 7) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dynamics_pipeline(dyn, NULL, READY, 7, ZERO7, 7) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dynamics_pipeline(dyn, panda, NULL, 7, ZERO7, 7) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dynamics_pipeline(dyn, panda, READY, 6, ZERO7, 7) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_dynamics_pipeline(dyn, panda, READY, 7, ZERO7, 8) == TSK_ERR_SIZE_MISMATCH);
  double qnan[7];
  memcpy(qnan, READY, sizeof qnan);
  qnan[4] = NAN;
  CHECK(tsk_dynamics_pipeline(dyn, panda, qnan, 7, ZERO7, 7) == TSK_ERR_NON_FINITE);
  qnan[4] = INFINITY;
  CHECK(tsk_dynamics_pipeline(dyn, panda, READY, 7, qnan, 7) == TSK_ERR_NON_FINITE);
  CHECK(tsk_dynamics_pipeline(dyn, mini, READY, 2, ZERO7, 2) == TSK_ERR_WRONG_MODEL);
  CHECK(tsk_dynamics_forward_kinematics(dyn, panda, READY, 3) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_dynamics_inverse_dynamics(dyn, panda, READY, ZERO7, NULL, 7) == TSK_ERR_NULL_POINTER);

  CHECK(tsk_dynamics_pipeline(dyn, panda, READY, 7, ZERO7, 7) == TSK_OK);
  double g[7];
  for (int i = 0; i < 7; ++i) g[i] = -1.0;
  CHECK(tsk_dynamics_get(dyn, 99, TSK_ROW_MAJOR, g, 7) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_dynamics_get(dyn, TSK_GRAVITY_TORQUE, 7, g, 7) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_dynamics_get(dyn, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g, 6) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_dynamics_get(dyn, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, NULL, 7) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_dynamics_get(NULL, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g, 7) == TSK_ERR_NULL_POINTER);
  CHECK(all_equal(g, -1.0, 7)); /* untouched by every failure */
  CHECK(tsk_dynamics_get(dyn, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g, 7) == TSK_OK);
  /* Pinocchio on example-robot-data's URDF (fingers locked), ready pose:
   * g = [0, -3.9878158574, -0.64400031967, 22.021020591, 0.63384618549, 2.2781645301, 3e-18] */
  CHECK(fabs(g[1] + 3.9878158574) < 1e-9 && fabs(g[3] - 22.021020591) < 1e-8 && fabs(g[5] - 2.2781645301) < 1e-9);

  size_t rows = 0, cols = 0;
  CHECK(tsk_dynamics_quantity_shape(dyn, TSK_JBAR, &rows, &cols) == TSK_OK && rows == 7 && cols == 6);
  CHECK(tsk_dynamics_quantity_shape(dyn, 42, &rows, &cols) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_dynamics_quantity_shape(dyn, TSK_JBAR, NULL, &cols) == TSK_ERR_NULL_POINTER);
  double j_row[42], j_col[42];
  CHECK(tsk_dynamics_get(dyn, TSK_JACOBIAN_BASE, TSK_ROW_MAJOR, j_row, 42) == TSK_OK);
  CHECK(tsk_dynamics_get(dyn, TSK_JACOBIAN_BASE, TSK_COLUMN_MAJOR, j_col, 42) == TSK_OK);
  int layout_ok = 1;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 7; ++c) layout_ok &= j_row[r * 7 + c] == j_col[c * 6 + r];
  CHECK(layout_ok);
  double t_tip[16], t_frame[16];
  CHECK(tsk_dynamics_get(dyn, TSK_O_T_TIP, TSK_COLUMN_MAJOR, t_tip, 16) == TSK_OK);
  CHECK(fabs(t_tip[12] - 0.30689) < 1e-4 && fabs(t_tip[14] - 0.59028) < 1e-4); /* libfranka-style column-major O_T_EE */
  CHECK(tsk_dynamics_frame_pose(dyn, panda, frame, TSK_COLUMN_MAJOR, t_frame, 16) == TSK_OK);
  CHECK(memcmp(t_tip, t_frame, sizeof t_tip) == 0);
  CHECK(tsk_dynamics_frame_pose(dyn, panda, 9999, TSK_COLUMN_MAJOR, t_frame, 16) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_dynamics_frame_pose(dyn, panda, frame, TSK_COLUMN_MAJOR, t_frame, 12) == TSK_ERR_SIZE_MISMATCH);
  double lambda[36], jbar[42], nt[49];
  CHECK(tsk_dynamics_get(dyn, TSK_TASK_INERTIA, TSK_ROW_MAJOR, lambda, 36) == TSK_OK);
  CHECK(tsk_dynamics_get(dyn, TSK_JBAR, TSK_ROW_MAJOR, jbar, 42) == TSK_OK);
  CHECK(tsk_dynamics_get(dyn, TSK_NULLSPACE_T, TSK_ROW_MAJOR, nt, 49) == TSK_OK);
  /* J·J̄ = I */
  double worst = 0.0;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) {
      double s = 0.0;
      for (int k = 0; k < 7; ++k) s += j_row[r * 7 + k] * jbar[k * 6 + c];
      worst = fmax(worst, fabs(s - (r == c)));
    }
  CHECK(worst < 1e-10);
  tsk_task_conditioning cond;
  CHECK(tsk_dynamics_conditioning(dyn, &cond) == TSK_OK && !cond.damped && cond.damping == 0.0);
  CHECK(tsk_dynamics_conditioning(dyn, NULL) == TSK_ERR_NULL_POINTER);
  tsk_singularity_metrics sm;
  CHECK(tsk_dynamics_singularity_metrics(dyn, &sm) == TSK_OK && sm.sigma_min_jacobian > 0.1 && sm.condition_task_inverse > 1.0);
  double tau[7];
  double ddq[7] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7};
  CHECK(tsk_dynamics_inverse_dynamics(dyn, panda, READY, ZERO7, ddq, 7) == TSK_OK);
  CHECK(tsk_dynamics_get(dyn, TSK_TAU, TSK_ROW_MAJOR, tau, 7) == TSK_OK);
  CHECK(isfinite(tau[0]) && fabs(tau[3] - g[3]) > 1e-3);

  /* payloads: NaN and negative mass refused, set then clear restores g bit for bit */
  const double com[3] = {0.0, 0.0, 0.05};
  const double inertia[9] = {1e-3, 0, 0, 0, 1e-3, 0, 0, 0, 1e-3};
  const double zero9[9] = {0};
  CHECK(tsk_model_set_load(panda, NAN, com, inertia) == TSK_ERR_NON_FINITE);
  CHECK(tsk_model_set_load(panda, -1.0, com, inertia) == TSK_ERR_MODEL);
  CHECK(tsk_model_set_load(panda, 1.0, NULL, inertia) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_set_load(NULL, 1.0, com, inertia) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_model_set_load(panda, 1.0, com, inertia) == TSK_OK);
  double g_loaded[7], g_again[7];
  CHECK(tsk_dynamics_pipeline(dyn, panda, READY, 7, ZERO7, 7) == TSK_OK);
  CHECK(tsk_dynamics_get(dyn, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g_loaded, 7) == TSK_OK);
  CHECK(fabs(g_loaded[3] - g[3]) > 1.0);
  CHECK(tsk_model_set_load(panda, 0.0, ZERO7, zero9) == TSK_OK);
  CHECK(tsk_dynamics_pipeline(dyn, panda, READY, 7, ZERO7, 7) == TSK_OK);
  CHECK(tsk_dynamics_get(dyn, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g_again, 7) == TSK_OK);
  CHECK(memcmp(g, g_again, sizeof g) == 0);
  CHECK(tsk_model_set_end_effector(panda, 0.0, ZERO7, zero9) == TSK_OK);

  /* the general (non-7) path */
  tsk_dynamics* dmini = NULL;
  CHECK(tsk_dynamics_new(mini, &dmini) == TSK_OK);
  const double q2[2] = {0.3, -0.4}, dq2[2] = {0.5, 0.1};
  CHECK(tsk_dynamics_pipeline(dmini, mini, q2, 2, dq2, 2) == TSK_OK); /* rank-2 task: damped, finite */
  double lam2[36];
  CHECK(tsk_dynamics_get(dmini, TSK_TASK_INERTIA, TSK_ROW_MAJOR, lam2, 36) == TSK_OK);
  int finite = 1;
  for (int i = 0; i < 36; ++i) finite &= isfinite(lam2[i]);
  CHECK(finite);
  CHECK(tsk_dynamics_conditioning(dmini, &cond) == TSK_OK && cond.damped);
  CHECK(tsk_dynamics_pipeline(dmini, panda, READY, 7, ZERO7, 7) == TSK_ERR_WRONG_MODEL);

  /* controller and simulator */
  tsk_controller* ctrl = NULL;
  CHECK(tsk_controller_new_panda(NULL, &ctrl) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_new_panda(mini, &ctrl) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_controller_new_panda(panda, &ctrl) == TSK_OK);
  const double k_bad[6] = {100, 100, -5, 10, 10, 10};
  const double k_ok[6] = {400, 400, 400, 20, 20, 20};
  CHECK(tsk_controller_set_stiffness(ctrl, k_bad, 6) == TSK_ERR_CONFIG);
  CHECK(tsk_controller_set_stiffness(ctrl, k_ok, 5) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_controller_set_stiffness(ctrl, NULL, 6) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_set_stiffness(ctrl, k_ok, 6) == TSK_OK);
  tsk_control_input cin;
  tsk_control_output cout;
  memset(&cin, 0, sizeof cin);
  memcpy(cin.q, READY, sizeof cin.q);
  cin.target_orientation[0] = 1.0;
  CHECK(tsk_controller_step(ctrl, NULL, &cout) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_step(ctrl, &cin, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_step(ctrl, &cin, &cout) == TSK_OK);
  cin.q[3] = NAN; /* NaN state: damping-only hold, status 4, finite torque */
  CHECK(tsk_controller_step(ctrl, &cin, &cout) == TSK_OK && cout.status == 4);
  int torque_finite = 1;
  for (int i = 0; i < 7; ++i) torque_finite &= isfinite(cout.tau[i]);
  CHECK(torque_finite);
  tsk_controller_counters cc;
  CHECK(tsk_controller_counters_get(ctrl, &cc) == TSK_OK && cc.steps == 2 && cc.non_finite == 1);
  CHECK(tsk_controller_counters_get(NULL, &cc) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_reset(ctrl) == TSK_OK && tsk_controller_reset(NULL) == TSK_ERR_NULL_POINTER);
  tsk_controller_free(ctrl);
  tsk_controller_free(NULL);
  tsk_simulator* simu = NULL;
  CHECK(tsk_simulator_new(panda, READY, 6, NAN, &simu) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_simulator_new(panda, qnan, 7, NAN, &simu) == TSK_ERR_NON_FINITE);
  CHECK(tsk_simulator_new(panda, READY, 7, INFINITY, &simu) == TSK_ERR_NON_FINITE);
  CHECK(tsk_simulator_new(panda, READY, 7, 0.2, &simu) == TSK_OK);
  CHECK(tsk_simulator_step(simu, ZERO7, 6) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_simulator_step(simu, NULL, 7) == TSK_ERR_NULL_POINTER);
  for (int k = 0; k < 10; ++k) CHECK(tsk_simulator_step(simu, ZERO7, 7) == TSK_OK);
  double sq[7], st = 0.0;
  CHECK(tsk_simulator_state(simu, sq, NULL, &st, NULL) == TSK_OK && fabs(st - 0.01) < 1e-12);
  /* zero torque with the robot adding gravity: the arm barely moves in 10 ms */
  double drift = 0.0;
  for (int i = 0; i < 7; ++i) drift = fmax(drift, fabs(sq[i] - READY[i]));
  CHECK(drift < 1e-3);
  tsk_simulator_free(simu);
  tsk_simulator_free(NULL);

  /* filters and perception geometry */
  const double fq[6] = {1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6}, fr[6] = {0.01, 0.01, 0.01, 1e-4, 1e-4, 1e-4};
  tsk_ft_filter* ft = NULL;
  CHECK(tsk_ft_filter_new(-1e-3, fq, fr, 1.0, 0.0, &ft) != TSK_OK && ft == NULL);
  CHECK(tsk_ft_filter_new(1e-3, NULL, fr, 1.0, 0.0, &ft) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_ft_filter_new(1e-3, fq, fr, NAN, 0.0, &ft) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_ft_filter_new(1e-3, fq, fr, 1.0, 30.0, &ft) == TSK_OK);
  double z[6] = {1.0, -2.0, 3.0, 0.1, 0.2, 0.3}, est[6];
  int sample = -1;
  for (int k = 0; k < 500; ++k) CHECK(tsk_ft_filter_step(ft, z, est, &sample) == TSK_OK && sample == 0);
  CHECK(fabs(est[0] - 1.0) < 1e-2 && fabs(est[2] - 3.0) < 1e-2);
  double z_nan[6] = {NAN, 0, 0, 0, 0, 0}, kept[6];
  memcpy(kept, est, sizeof kept);
  CHECK(tsk_ft_filter_step(ft, z_nan, est, &sample) == TSK_OK && sample == 1);
  CHECK(memcmp(kept, est, sizeof kept) == 0);
  double z_out[6] = {500.0, -2.0, 3.0, 0.1, 0.2, 0.3};
  CHECK(tsk_ft_filter_step(ft, z_out, est, &sample) == TSK_OK && sample == 2); /* gated outlier */
  tsk_ft_filter_free(ft);
  tsk_ft_filter_free(NULL);
  tsk_lowpass6* lp = NULL;
  CHECK(tsk_lowpass6_new(1e-3, 2000.0, &lp) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_lowpass6_new(1e-3, 100.0, &lp) == TSK_OK);
  double x0[6] = {0}, x1[6] = {1, 1, 1, 1, 1, 1}, y[6];
  CHECK(tsk_lowpass6_step(lp, x0, y) == TSK_OK);
  CHECK(tsk_lowpass6_step(lp, x1, y) == TSK_OK);
  /* libfranka: gain = dt / (dt + 1/(2π fc)) */
  const double gain = 1e-3 / (1e-3 + 1.0 / (2.0 * 3.14159265358979323846 * 100.0));
  CHECK(fabs(y[0] - gain) < 1e-15);
  double y_before[6];
  memcpy(y_before, y, sizeof y);
  CHECK(tsk_lowpass6_step(lp, z_nan, y) == TSK_ERR_NON_FINITE && memcmp(y, y_before, sizeof y) == 0);
  tsk_lowpass6_free(lp);
  const double src[8] = {0, 0, 500, 0, 500, 500, 0, 500};
  const double dst[8] = {0, 0, 0.125, 0, 0.125, 0.125, 0, 0.125};
  const double collinear[8] = {0, 0, 1, 1, 2, 2, 3, 3};
  double h[9];
  CHECK(tsk_homography_from_points(src, collinear, h) == TSK_ERR_DEGENERATE);
  CHECK(tsk_homography_from_points(src, dst, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_homography_from_points(src, dst, h) == TSK_OK);
  CHECK(fabs(h[0] - 0.125 / 500) < 1e-15 && fabs(h[4] - 0.125 / 500) < 1e-15 && fabs(h[8] - 1.0) < 1e-15 && fabs(h[1]) < 1e-15);

  /* shape metrics of a contour: a 64-gon of radius 10 against the circle it approximates */
  double poly[128];
  for (int k = 0; k < 64; ++k) {
    poly[2 * k] = 3.0 + 10.0 * cos(2 * 3.14159265358979323846 * k / 64);
    poly[2 * k + 1] = -2.0 + 10.0 * sin(2 * 3.14159265358979323846 * k / 64);
  }
  const double circle_centre[2] = {3.0, -2.0};
  tsk_shape_metrics sh;
  CHECK(tsk_shape_metrics_of_contour(poly, 64, circle_centre, 10.0, &sh) == TSK_OK);
  /* polygon area / circle area = (64/2π)·sin(2π/64) */
  CHECK(fabs(sh.area_ratio - 64.0 / (2 * 3.14159265358979323846) * sin(2 * 3.14159265358979323846 / 64)) < 1e-12);
  CHECK(sh.centre_offset < 1e-12 && fabs(sh.x_over_y - 1.0) < 1e-2);
  CHECK(tsk_shape_metrics_of_contour(poly, 2, circle_centre, 10.0, &sh) == TSK_ERR_DEGENERATE);
  CHECK(tsk_shape_metrics_of_contour(collinear, 4, circle_centre, 10.0, &sh) == TSK_ERR_DEGENERATE);
  CHECK(tsk_shape_metrics_of_contour(NULL, 4, circle_centre, 10.0, &sh) == TSK_ERR_NULL_POINTER);

  /* EMG: constant 0.5 activity on all 8 channels, rest 0, MVC 1 → co-contraction 0.5 */
  tsk_emg_config ec;
  memset(&ec, 0, sizeof ec);
  ec.sample_time = 1.0 / 200.0;
  ec.envelope_cutoff_hz = 4.0;
  for (int i = 0; i < 8; ++i) {
    ec.rest[i] = 0.0;
    ec.mvc[i] = 1.0;
    ec.agonist[i] = i < 4;
    ec.antagonist[i] = i >= 4;
  }
  ec.cocontraction_low = 0.0;
  ec.cocontraction_high = 1.0;
  ec.min_scale = 0.5;
  ec.max_scale = 2.0;
  tsk_emg* emg = NULL;
  tsk_emg_config ec_bad = ec;
  ec_bad.mvc[3] = -1.0; /* MVC below rest */
  CHECK(tsk_emg_new(&ec_bad, &emg) != TSK_OK && emg == NULL);
  CHECK(tsk_emg_new(NULL, &emg) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_emg_new(&ec, &emg) == TSK_OK);
  double raw[8];
  tsk_emg_output eo;
  for (int k = 0; k < 2000; ++k) {
    for (int i = 0; i < 8; ++i) raw[i] = (k % 2 ? 0.5 : -0.5); /* rectification makes it 0.5 */
    CHECK(tsk_emg_step(emg, raw, &eo) == TSK_OK);
  }
  CHECK(fabs(eo.cocontraction - 0.5) < 1e-3 && fabs(eo.stiffness_scale - 1.25) < 2e-3);
  raw[0] = NAN;
  tsk_emg_output eo_kept = eo;
  CHECK(tsk_emg_step(emg, raw, &eo) == TSK_ERR_NON_FINITE && memcmp(&eo, &eo_kept, sizeof eo) == 0);
  tsk_emg_free(emg);
  tsk_emg_free(NULL);

  /* skills: missing and corrupt files */
  tsk_skill* skill = (tsk_skill*)0x1;
  CHECK(tsk_skill_load("/nonexistent/skill.json", &skill) == TSK_ERR_IO && skill == (tsk_skill*)0x1);
  CHECK(tsk_skill_load(NULL, &skill) == TSK_ERR_NULL_POINTER);
  char corrupt_path[64]; /* per process: the shared, static and valgrind runs may overlap */
  snprintf(corrupt_path, sizeof corrupt_path, "teleskill_test_corrupt_skill_%ld.json", (long)getpid());
  FILE* fp = fopen(corrupt_path, "w");
  if (fp) {
    fputs("{\"format\": \"teleskill-skill\", \"version\": 1, \"name\": \"trunc", fp);
    fclose(fp);
  }
  CHECK(tsk_skill_load(corrupt_path, &skill) == TSK_ERR_SKILL_FILE && skill == (tsk_skill*)0x1);
  remove(corrupt_path);
  tsk_skill_free(NULL);
  tsk_dmp_free(NULL);
  CHECK(tsk_dmp_new(NULL, 1e-3, 0.0, READY, READY, NULL) == TSK_ERR_NULL_POINTER);

  /* freed twice, or freed through another type's _free: detected, ignored, reported (the
   * library keeps a registry of live handles; valgrind would flag any heap corruption) */
  {
    tsk_model* m2 = NULL;
    tsk_dynamics* d2 = NULL;
    tsk_controller* c2 = NULL;
    tsk_simulator* s2 = NULL;
    tsk_library* lib2 = NULL;
    tsk_moving_average* ma2 = NULL;
    tsk_bridge* br2 = NULL;
    tsk_bridge_config bc;
    const double p3[3] = {0.3, 0.0, 0.5}, q4[4] = {1, 0, 0, 0};
    CHECK(tsk_model_new_panda(&m2) == TSK_OK && tsk_dynamics_new(m2, &d2) == TSK_OK);
    CHECK(tsk_controller_new_panda(m2, &c2) == TSK_OK && tsk_simulator_new(m2, READY, 7, NAN, &s2) == TSK_OK);
    CHECK(tsk_library_new(&lib2) == TSK_OK && tsk_moving_average_new(4, 3, &ma2) == TSK_OK);
    CHECK(tsk_bridge_config_default(&bc) == TSK_OK && tsk_bridge_new(&bc, p3, q4, &br2) == TSK_OK);
    tsk_dynamics_free((tsk_dynamics*)m2); /* a model passed to the dynamics' free: ignored */
    CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "not a live handle") != NULL);
    size_t nq2 = 0;
    CHECK(tsk_model_nq(m2, &nq2) == TSK_OK && nq2 == 7); /* the model survived */
    tsk_controller_free(c2);
    tsk_controller_free(c2);
    tsk_simulator_free(s2);
    tsk_simulator_free(s2);
    tsk_library_free(lib2);
    tsk_library_free(lib2);
    tsk_moving_average_free(ma2);
    tsk_moving_average_free(ma2);
    tsk_bridge_free(br2);
    tsk_bridge_free(br2);
    tsk_dynamics_free(d2);
    tsk_dynamics_free(d2);
    CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "tsk_dynamics_free: not a live handle") != NULL);
    tsk_model_free(m2);
    tsk_model_free(m2);
    tsk_model_free((tsk_model*)&nq2); /* not a handle at all */
  }

  tsk_dynamics_free(dmini);
  tsk_dynamics_free(dyn);
  tsk_model_free(mini);
  tsk_model_free(panda);
  return tsk_check_summary();
}
