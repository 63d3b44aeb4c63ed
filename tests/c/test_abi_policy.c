/* C ABI contract test, learned policies: tsk_policy_* (load + spec checks + inference) on the
 * Chapter 8 reference model that tests/python/policy_models.py builds with pip onnx (its
 * directory is argv[1]; CMake generates it in a fixture), and the executor/feed pair: bounds
 * refuse a 20 cm jump, NaN and out-of-workspace chunks, the watchdog holds a silent policy,
 * good chunks move the reference smoothly. Bad inputs give the documented status. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tsk_check.h"

static char path_buf[3][1024];

static const char* in_dir(const char* dir, const char* name, int k) {
  snprintf(path_buf[k], sizeof path_buf[k], "%s/%s", dir, name);
  return path_buf[k];
}

static void policy_checks(const char* dir) {
  const char* model = in_dir(dir, "model.onnx", 0);
  const char* spec = in_dir(dir, "spec.json", 1);
  tsk_policy* p = NULL;
  CHECK(tsk_policy_load(NULL, spec, &p) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_policy_load(model, spec, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_policy_load(in_dir(dir, "missing.onnx", 2), spec, &p) == TSK_ERR_POLICY_MODEL && p == NULL);
  CHECK(tsk_policy_load(model, in_dir(dir, "missing.json", 2), &p) == TSK_ERR_POLICY_SPEC && p == NULL);
  /* a spec whose pose input has the wrong shape: refused as a mismatch, with the name */
  FILE* f = fopen(in_dir(dir, "wrong_spec.json", 2), "w");
  CHECK(f != NULL);
  if (f) {
    fputs("{\"format\": \"teleskill-policy-spec/1\", \"rate_hz\": 20, \"inputs\": ["
          "{\"name\": \"image\", \"modality\": \"image\", \"shape\": [1, 1, 64, 64]},"
          "{\"name\": \"force\", \"modality\": \"wrench\", \"shape\": [1, 6]},"
          "{\"name\": \"pose\", \"modality\": \"position\", \"shape\": [1, 3]}],"
          "\"action\": {\"output\": \"n_step\", \"representation\": \"delta\", \"steps\": 10, \"shape\": [1, 10, 6]},"
          "\"outputs\": [{\"name\": \"next_step\", \"shape\": [1, 6]}]}", f);
    fclose(f);
  }
  CHECK(tsk_policy_load(model, path_buf[2], &p) == TSK_ERR_POLICY_MISMATCH && p == NULL);
  char msg[512];
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "input pose") != NULL);

  CHECK(tsk_policy_load(model, spec, &p) == TSK_OK && p != NULL);
  tsk_policy_info info;
  CHECK(tsk_policy_info_get(p, &info) == TSK_OK);
  CHECK(info.steps == 10 && info.rate_hz == 20.0 && info.image_len == 64 * 64);

  static float image[64 * 64];
  for (int i = 0; i < 64 * 64; ++i) image[i] = (float)((i * 37) % 101) / 100.0f;
  tsk_observation obs;
  memset(&obs, 0, sizeof obs);
  obs.time = 1.0;
  obs.position[0] = 0.3; obs.position[2] = 0.5;
  obs.orientation[1] = 1.0; /* 180° about x */
  tsk_action_chunk a, b;
  memset(&a, 0, sizeof a);
  CHECK(tsk_policy_infer(p, &obs, image, 100, &a) == TSK_ERR_SIZE_MISMATCH && a.len == 0);
  CHECK(tsk_policy_infer(p, &obs, NULL, 0, &a) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_policy_infer(NULL, &obs, image, 4096, &a) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_policy_infer(p, &obs, image, 4096, &a) == TSK_OK);
  CHECK(a.len == 10 && a.observation_time == 1.0 && fabs(a.period - 0.05) < 1e-15);
  int finite = 1;
  double qn = 0;
  for (size_t i = 0; i < a.len; ++i) {
    for (int k = 0; k < 3; ++k) finite &= isfinite(a.waypoints[i].position[k]);
    qn = 0;
    for (int k = 0; k < 4; ++k) qn += a.waypoints[i].orientation[k] * a.waypoints[i].orientation[k];
  }
  CHECK(finite && fabs(qn - 1.0) < 1e-9);
  CHECK(tsk_policy_infer(p, &obs, image, 4096, &b) == TSK_OK && memcmp(&a, &b, sizeof a) == 0); /* deterministic */
  obs.wrench[2] = NAN;
  CHECK(tsk_policy_infer(p, &obs, image, 4096, &b) == TSK_ERR_SIZE_MISMATCH);
  tsk_policy_free(p);
  tsk_policy_free(NULL);
}

static void executor_checks(void) {
  tsk_policy_executor_config cfg;
  CHECK(tsk_policy_executor_config_default(0.05, 10, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_policy_executor_config_default(0.05, 10, &cfg) == TSK_OK);
  CHECK(cfg.mode == TSK_POLICY_ENSEMBLE && cfg.stale_periods == 3 && cfg.max_step == 0.02 && cfg.steps == 10);
  const double p0[3] = {0.3, 0.0, 0.5}, q0[4] = {0, 1, 0, 0};
  tsk_policy_executor* ex = NULL;
  tsk_policy_feed* feed = NULL;
  tsk_policy_executor_config bad = cfg;
  bad.max_step = -1;
  CHECK(tsk_policy_executor_new(&bad, p0, q0, 0.0, &ex, &feed) == TSK_ERR_CONFIG && ex == NULL);
  bad = cfg;
  bad.mode = 7;
  CHECK(tsk_policy_executor_new(&bad, p0, q0, 0.0, &ex, &feed) == TSK_ERR_CONFIG);
  const double nanp[3] = {NAN, 0, 0};
  CHECK(tsk_policy_executor_new(&cfg, nanp, q0, 0.0, &ex, &feed) == TSK_ERR_NON_FINITE);
  CHECK(tsk_policy_executor_new(&cfg, p0, q0, 0.0, &ex, &feed) == TSK_OK && ex && feed);

  tsk_reference r;
  int32_t status = -1;
  tsk_policy_counters c;
  tsk_action_chunk chunk;
  memset(&chunk, 0, sizeof chunk);
  chunk.len = 0;
  CHECK(tsk_policy_feed_push(feed, &chunk) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_policy_executor_step(ex, 0.0, 0.0, &r, &status) == TSK_ERR_NON_FINITE);

  double t = 0.0;
  double max_jump = 0.0, prev_x = p0[0];
  for (int k = 0; k < 3000; ++k, t += 1e-3) {
    if (k % 50 == 0) {
      chunk.observation_time = t;
      chunk.period = 0.05;
      chunk.len = 10;
      for (int i = 0; i < 10; ++i) {
        double x = p0[0] + 0.002 * (k / 50 + i + 1); /* 4 cm/s along x */
        if (x > p0[0] + 0.05) x = p0[0] + 0.05;
        chunk.waypoints[i].position[0] = x;
        chunk.waypoints[i].position[1] = p0[1];
        chunk.waypoints[i].position[2] = p0[2];
        memcpy(chunk.waypoints[i].orientation, q0, sizeof q0);
      }
      if (k >= 2000 && k < 2200) chunk.waypoints[4].position[0] += 0.20;         /* 20 cm jump */
      if (k >= 2200 && k < 2400) chunk.waypoints[2].position[1] = NAN;           /* NaN */
      if (k >= 2400 && k < 2600) chunk.waypoints[0].position[2] = -1.0;          /* below the workspace */
      if (k < 2600) CHECK(tsk_policy_feed_push(feed, &chunk) == TSK_OK);         /* then silent */
    }
    CHECK(tsk_policy_executor_step(ex, t, 1e-3, &r, &status) == TSK_OK);
    double dx = fabs(r.position[0] - prev_x);
    if (dx > max_jump) max_jump = dx;
    prev_x = r.position[0];
  }
  CHECK(tsk_policy_executor_counters(ex, &c) == TSK_OK);
  CHECK(c.accepted == 40 && c.rejected_step == 4 && c.rejected_non_finite == 4 && c.rejected_workspace == 4);
  CHECK(c.holds == 1 && status == 2); /* the watchdog held the silent policy */
  CHECK(fabs(r.position[0] - (p0[0] + 0.05)) < 5e-3); /* reached (and held near) the target, not the jump */
  CHECK(max_jump < 0.5 * 1e-3 + 1e-9);               /* never faster than the bridge's 0.5 m/s */
  CHECK(isfinite(r.position[1]) && fabs(r.position[2] - p0[2]) < 1e-9);
  tsk_policy_executor_free(ex);
  tsk_policy_feed_free(feed);
  tsk_policy_executor_free(NULL);
  tsk_policy_feed_free(NULL);
}

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s REFERENCE_MODEL_DIR (made by tests/python/policy_models.py reference DIR)\n", argv[0]);
    return 2;
  }
  policy_checks(argv[1]);
  executor_checks();
  return tsk_check_summary();
}
