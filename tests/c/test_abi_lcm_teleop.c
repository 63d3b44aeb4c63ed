/* C ABI contract test, LCM for teleoperation and the robot loop: the teleop_state_t subscriber
 * replaying a log of hand-encoded messages (file://?speed=0, no multicast needed) with its ages,
 * refusals and end of replay; the robot-loop publisher writing tsk_robot_step cycles through
 * liblcm's file:// provider, checked by an independent big-endian decode of controller_status_t and
 * robot_state_t. Bad inputs: NULL, bounds, bad phase/mode values. */
#define _POSIX_C_SOURCE 200809L
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include "tsk_check.h"

/* lcm-gen's C output: teleop_state_t __get_hash = 0x49c5f0e05d4122eb, wrench_t 0x9667506a7b40ff39;
 * fingerprint = rotl64(hash, 1) (no nested types). */
#define TELEOP_STATE_FP 0x938be1c0ba8245d6ULL
#define WRENCH_FP 0x2ccea0d4f681fe73ULL
#define CONTROLLER_STATUS_SIZE 84 /* 8 fp + 8 utime + 4 status + 6 * 8 counters + 2 * 8 times */
#define ROBOT_STATE_SIZE 537

static const double Q0[7] = {0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785};
static char g_dir[4096];

static void path_in_dir(char* out, size_t n, const char* name) {
  snprintf(out, n, "%s/tsk_abi_lcm_teleop_%ld_%s", g_dir, (long)getpid(), name);
}

static int64_t now_us(void) {
  struct timeval tv;
  gettimeofday(&tv, NULL);
  return (int64_t)tv.tv_sec * 1000000 + tv.tv_usec;
}

static uint64_t be64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}
static int32_t be32(const uint8_t* p) { return (int32_t)(((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3]); }
static double bef64(const uint8_t* p) {
  uint64_t u = be64(p);
  double d;
  memcpy(&d, &u, 8);
  return d;
}
static uint8_t* put64(uint8_t* p, uint64_t v) {
  for (int i = 7; i >= 0; --i) *p++ = (uint8_t)(v >> (8 * i));
  return p;
}
static uint8_t* put32(uint8_t* p, uint32_t v) {
  for (int i = 3; i >= 0; --i) *p++ = (uint8_t)(v >> (8 * i));
  return p;
}
static uint8_t* putf64(uint8_t* p, double d) {
  uint64_t u;
  memcpy(&u, &d, 8);
  return put64(p, u);
}

/* teleop_state_t by hand (LCM rules: big-endian, fields in declaration order) */
static size_t encode_teleop(uint8_t* buf, int64_t utime, double x, double twist5, int32_t buttons, uint8_t clutch, int8_t mode) {
  uint8_t* p = put64(buf, TELEOP_STATE_FP);
  p = put64(p, (uint64_t)utime);
  double pos[3] = {x, -0.05, 0.2}, quat[4] = {0.0, 1.0, 0.0, 0.0}, tw[6] = {0.1, 0, 0, 0, 0, twist5}, ff[3] = {0.5, -1.5, 2.0};
  for (int i = 0; i < 3; ++i) p = putf64(p, pos[i]);
  for (int i = 0; i < 4; ++i) p = putf64(p, quat[i]);
  for (int i = 0; i < 6; ++i) p = putf64(p, tw[i]);
  p = put32(p, (uint32_t)buttons);
  *p++ = clutch;
  for (int i = 0; i < 3; ++i) p = putf64(p, ff[i]);
  *p++ = (uint8_t)mode;
  return (size_t)(p - buf);
}

static void teleop_subscriber(void) {
  char path[4200], url[4300];
  path_in_dir(path, sizeof path, "teleop.lcmlog");
  snprintf(url, sizeof url, "file://%s?speed=0", path);
  int64_t utime0 = now_us() - 2000000; /* produced 2 s ago */
  tsk_lcm_log* log = NULL;
  CHECK(tsk_lcm_log_open_write(path, &log) == TSK_OK);
  uint8_t buf[256];
  for (int k = 0; k < 4; ++k) {
    size_t n = encode_teleop(buf, utime0 + k, 0.1 + 0.01 * k, 0.2 * k, 1 + (k & 1), (uint8_t)(k & 1), 1);
    CHECK(n == 8 + 8 + 13 * 8 + 4 + 1 + 3 * 8 + 1);
    CHECK(tsk_lcm_log_write(log, "TELEOP", utime0 + k, buf, n, 0) == TSK_OK);
  }
  size_t n = encode_teleop(buf, utime0 + 10, NAN, 0.0, 0, 0, 1); /* NaN: refused */
  CHECK(tsk_lcm_log_write(log, "TELEOP", utime0 + 10, buf, n, 0) == TSK_OK);
  n = encode_teleop(buf, utime0 + 11, 0.3, 0.0, 0, 0, 9); /* unknown mode: refused */
  CHECK(tsk_lcm_log_write(log, "TELEOP", utime0 + 11, buf, n, 0) == TSK_OK);
  n = encode_teleop(buf, utime0 + 12, 0.3, 0.0, 0, 0, 1);
  CHECK(tsk_lcm_log_write(log, "OTHER", utime0 + 12, buf, n, 0) == TSK_OK); /* another channel */
  tsk_lcm_log_free(log);

  tsk_lcm_teleop_subscriber* sub = NULL;
  CHECK(tsk_lcm_teleop_subscriber_new(url, NULL, &sub) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_teleop_subscriber_new(url, "", &sub) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_lcm_teleop_subscriber_new(url, "TELEOP", NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_teleop_subscriber_new("nonsense-provider://x", "TELEOP", &sub) == TSK_ERR_LCM);
  CHECK(tsk_lcm_teleop_subscriber_new(url, "TELEOP", &sub) == TSK_OK);
  tsk_lcm_teleop_state st;
  tsk_lcm_message_age age;
  uint64_t rejected = 0;
  CHECK(tsk_lcm_teleop_subscriber_poll(sub, -1, &st, &age, NULL) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_teleop_subscriber_poll(sub, 10, NULL, &age, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_teleop_subscriber_poll(sub, 10, &st, NULL, NULL) == TSK_ERR_NULL_POINTER);
  tsk_status s = TSK_ERR_LCM_NO_MESSAGE;
  for (int i = 0; i < 50 && (s != TSK_OK || rejected < 2); ++i) s = tsk_lcm_teleop_subscriber_poll(sub, 100, &st, &age, &rejected);
  CHECK(s == TSK_OK);
  CHECK(rejected == 2);
  CHECK(st.utime == utime0 + 3);
  CHECK(st.leader_position[0] == 0.1 + 0.01 * 3 && st.leader_position[1] == -0.05 && st.leader_position[2] == 0.2);
  CHECK(st.leader_orientation[0] == 0.0 && st.leader_orientation[1] == 1.0);
  CHECK(st.leader_twist[0] == 0.1 && st.leader_twist[5] == 0.2 * 3);
  CHECK(st.buttons == 2 && st.clutch_engaged == 1 && st.mode == 1);
  CHECK(st.force_feedback[0] == 0.5 && st.force_feedback[1] == -1.5 && st.force_feedback[2] == 2.0);
  CHECK(age.since_sent >= 2.0 && age.since_sent < 60.0);
  CHECK(age.since_received >= 0.0 && age.since_received < 10.0);
  struct timespec pause = {0, 100000000};
  nanosleep(&pause, NULL);
  tsk_lcm_message_age later;
  CHECK(tsk_lcm_teleop_subscriber_poll(sub, 1000, &st, &later, NULL) == TSK_OK); /* the replay ended: at once */
  CHECK(later.since_received >= age.since_received + 0.1);
  tsk_lcm_teleop_subscriber_free(sub);
  tsk_lcm_teleop_subscriber_free(NULL);
  unlink(path);
}

static void sim_state(const tsk_simulator* sim, tsk_robot_state* s, int k) {
  double wrench[6];
  memset(s, 0, sizeof *s);
  CHECK(tsk_simulator_state(sim, s->q, s->dq, &s->time, wrench) == TSK_OK);
  CHECK(tsk_simulator_tip_pose(sim, s->O_T_EE, 16) == TSK_OK);
  for (int j = 0; j < 7; ++j) s->tau_J[j] = 0.5 * j + 0.01 * k;
  s->O_F_ext_hat_K[2] = -0.1 * k;
}

static void robot_publisher(void) {
  char path[4200], url[4300];
  path_in_dir(path, sizeof path, "robot.lcmlog");
  snprintf(url, sizeof url, "file://%s?mode=w", path);
  tsk_lcm_robot_publisher* pub = NULL;
  CHECK(tsk_lcm_robot_publisher_new(url, "RB_", 0, 1e-3, &pub) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_lcm_robot_publisher_new(url, "RB_", 64, 0.0, &pub) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_robot_publisher_new(url, "RB_", 64, NAN, &pub) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_robot_publisher_new(url, NULL, 64, 1e-3, &pub) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_robot_publisher_new(url, "RB_", 64, 1e-3, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_robot_publisher_new(url, "RB_", 256, 1e-3, &pub) == TSK_OK);

  tsk_model* fr3 = NULL;
  CHECK(tsk_model_new_fr3(&fr3) == TSK_OK);
  tsk_robot* r = NULL;
  CHECK(tsk_robot_new(fr3, NULL, NULL, &r) == TSK_OK);
  tsk_simulator* sim = NULL;
  CHECK(tsk_simulator_new(fr3, Q0, 7, -10.0, &sim) == TSK_OK);
  tsk_robot_state s;
  tsk_robot_output out;
  sim_state(sim, &s, 0);
  CHECK(tsk_robot_start(r, &s) == TSK_OK);
  enum { N = 50 };
  uint64_t compute_ns[N];
  double tau0[N];
  int64_t t0 = 1700000000000000LL;
  for (int k = 0; k < N; ++k) {
    sim_state(sim, &s, k);
    CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
    CHECK(tsk_lcm_robot_publisher_push(pub, t0 + k, &s, &out) == TSK_OK);
    compute_ns[k] = out.compute_ns;
    tau0[k] = out.tau[0];
    CHECK(tsk_simulator_step(sim, out.tau, 7) == TSK_OK);
  }
  /* bad inputs push nothing */
  CHECK(tsk_lcm_robot_publisher_push(NULL, 0, &s, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_robot_publisher_push(pub, 0, NULL, &out) == TSK_ERR_NULL_POINTER);
  tsk_robot_output bad = out;
  bad.phase = 17;
  CHECK(tsk_lcm_robot_publisher_push(pub, 0, &s, &bad) == TSK_ERR_INVALID_PARAMETER);
  bad = out;
  bad.mode = -3;
  CHECK(tsk_lcm_robot_publisher_push(pub, 0, &s, &bad) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_robot_publisher_flush(pub, -1) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_robot_publisher_flush(pub, 5000) == TSK_OK);
  tsk_lcm_stats stats;
  CHECK(tsk_lcm_robot_publisher_stats(pub, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_robot_publisher_stats(pub, &stats) == TSK_OK);
  CHECK(stats.queued == 3 * N && stats.published == 3 * N && stats.dropped == 0 && stats.failed == 0);
  tsk_lcm_robot_publisher_free(pub);
  tsk_lcm_robot_publisher_free(NULL);

  tsk_lcm_log* log = NULL;
  CHECK(tsk_lcm_log_open_read(path, &log) == TSK_OK);
  char channel[64];
  size_t channel_len = 0, data_len = 0;
  int64_t ts = 0;
  uint8_t data[1024];
  int n_state = 0, n_status = 0, n_wrench = 0;
  double max_s = 0.0;
  while (tsk_lcm_log_read_next(log, channel, sizeof channel, &channel_len, &ts, data, sizeof data, &data_len) == TSK_OK) {
    if (strcmp(channel, "RB_CONTROLLER_STATUS") == 0) {
      int k = n_status++;
      CHECK(data_len == CONTROLLER_STATUS_SIZE);
      CHECK((int64_t)be64(data + 8) == t0 + k);
      CHECK((int64_t)be64(data + 20) == k + 1); /* cycles */
      double secs = (double)compute_ns[k] * 1e-9;
      max_s = fmax(max_s, secs);
      CHECK(bef64(data + 68) == secs); /* compute_time_last */
      CHECK(bef64(data + 76) == max_s); /* compute_time_max */
      CHECK(secs > 0.0 && secs < 0.5);
      CHECK(be32(data + 16) == TSK_CTRL_WORKING);
    } else if (strcmp(channel, "RB_ROBOT_STATE") == 0) {
      int k = n_state++;
      CHECK(data_len == ROBOT_STATE_SIZE);
      /* tau_j (4th array) carries what was fed; tau_j_d (5th) the torque sent */
      CHECK(bef64(data + 16 + 3 * 56) == 0.01 * k);
      CHECK(bef64(data + 16 + 4 * 56) == tau0[k]);
    } else if (strcmp(channel, "RB_WRENCH") == 0) {
      int k = n_wrench++;
      CHECK(be64(data) == WRENCH_FP);
      /* fp, utime, frame_id "base" (u32 5 + 5 bytes), raw[6] */
      CHECK(be32(data + 16) == 5 && memcmp(data + 20, "base", 5) == 0);
      CHECK(bef64(data + 25 + 2 * 8) == -0.1 * k);
    }
  }
  CHECK(n_state == N && n_status == N && n_wrench == N);
  tsk_lcm_log_free(log);
  tsk_simulator_free(sim);
  tsk_robot_free(r);
  tsk_model_free(fr3);
  unlink(path);
}

int main(void) {
  if (!getcwd(g_dir, sizeof g_dir)) return 2;
  const char* tmp = getenv("TMPDIR");
  if (tmp && *tmp == '/') snprintf(g_dir, sizeof g_dir, "%s", tmp);
  teleop_subscriber();
  robot_publisher();
  return tsk_check_summary();
}
