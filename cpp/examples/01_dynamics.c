/* 01_dynamics (C): the built-in Panda's gravity torque, task-space inertia and null-space
 * projector at the ready pose — the same scenario as 01_dynamics.cpp, .py and .rs. */
#include <teleskill/teleskill.h>

#include <stdio.h>

int main(void) {
  const double q[7] = {0.0, -0.785398163397448, 0.0, -2.356194490192345, 0.0, 1.570796326794897, 0.785398163397448};
  const double dq[7] = {0};
  tsk_model* model = NULL;
  tsk_dynamics* dyn = NULL;
  tsk_status s = tsk_model_new_panda(&model);
  if (s == TSK_OK) s = tsk_dynamics_new(model, &dyn);
  if (s == TSK_OK) s = tsk_dynamics_pipeline(dyn, model, q, 7, dq, 7);
  double g[7], lambda[36], t[16];
  if (s == TSK_OK) s = tsk_dynamics_get(dyn, TSK_GRAVITY_TORQUE, TSK_ROW_MAJOR, g, 7);
  if (s == TSK_OK) s = tsk_dynamics_get(dyn, TSK_TASK_INERTIA, TSK_ROW_MAJOR, lambda, 36);
  if (s == TSK_OK) s = tsk_dynamics_get(dyn, TSK_O_T_TIP, TSK_ROW_MAJOR, t, 16);
  if (s != TSK_OK) {
    fprintf(stderr, "teleskill: %s\n", tsk_status_str(s));
    return 1;
  }
  printf("teleskill %s\nflange position: %.4f %.4f %.4f\ng(q):", tsk_version(), t[3], t[7], t[11]);
  for (int i = 0; i < 7; ++i) printf(" %.4f", g[i]);
  printf("\nLambda diagonal:");
  for (int i = 0; i < 6; ++i) printf(" %.4f", lambda[i * 6 + i]);
  printf("\n");
  tsk_dynamics_free(dyn);
  tsk_model_free(model);
  return 0;
}
