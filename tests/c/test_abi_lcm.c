/* C ABI contract test, LCM: the publisher (controller step → robot_state_t, controller_status_t,
 * wrench_t) writing through liblcm's file:// provider, the log reader checking those bytes by an
 * independent big-endian decode, the log writer, and the cartesian_target_t subscriber replaying a
 * log (file://?speed=0, no multicast needed). Bad inputs: NULL, short buffers, bounds. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tsk_check.h"

/* lcm-gen's C output for lcm_types/cartesian_target_t.lcm: __get_hash = 0xc6be97a93fb4c21b,
 * fingerprint = rotl64(hash, 1) (no nested types). */
#define CARTESIAN_TARGET_FP 0x8d7d2f527f698437ULL
#define ROBOT_STATE_SIZE 537 /* 8 fingerprint + 8 utime + (42 + 16 + 6) * 8 + 1 + 4 + 4 */

static char g_dir[4096];

static void path_in_dir(char* out, size_t n, const char* name) {
  snprintf(out, n, "%s/tsk_abi_lcm_%ld_%s", g_dir, (long)getpid(), name);
}

static uint64_t be64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}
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
static uint8_t* putf64(uint8_t* p, double d) {
  uint64_t u;
  memcpy(&u, &d, 8);
  return put64(p, u);
}

/* cartesian_target_t encoded by hand (LCM rules: big-endian, fields in declaration order) */
static size_t encode_target(uint8_t* buf, uint64_t fp, int64_t utime, double x, double stiffness0) {
  uint8_t* p = put64(buf, fp);
  p = put64(p, (uint64_t)utime);
  double pos[3] = {x, 0.1, 0.2}, quat[4] = {1, 0, 0, 0}, tw[6] = {0.01, 0, 0, 0, 0, 0.02}, acc[6] = {0};
  for (int i = 0; i < 3; ++i) p = putf64(p, pos[i]);
  for (int i = 0; i < 4; ++i) p = putf64(p, quat[i]);
  for (int i = 0; i < 6; ++i) p = putf64(p, tw[i]);
  for (int i = 0; i < 6; ++i) p = putf64(p, acc[i]);
  *p++ = 1; /* override_stiffness */
  for (int i = 0; i < 6; ++i) p = putf64(p, i == 0 ? stiffness0 : 500.0);
  return (size_t)(p - buf);
}

static void step(int i, tsk_control_input* in, tsk_control_output* out) {
  memset(in, 0, sizeof *in);
  memset(out, 0, sizeof *out);
  for (int j = 0; j < 7; ++j) {
    in->q[j] = 0.1 * j + 0.001 * i;
    out->tau[j] = -1.0 * j;
  }
  in->wrench_ext[2] = -5.0;
  in->mode = TSK_MODE_IMPEDANCE;
  out->position[0] = 0.4;
  out->position[2] = 0.6;
  out->orientation[0] = 1.0;
  out->status = TSK_CTRL_WORKING;
  out->safety_flags = TSK_SAFETY_SATURATED;
}

static void statuses(void) {
  for (int s = 800; s <= 806; ++s) CHECK(strcmp(tsk_status_str(s), "unknown status") != 0);
  CHECK(strcmp(tsk_status_str(807), "unknown status") == 0);
}

static void publisher_and_reader(void) {
  char path[4200], url[4300];
  path_in_dir(path, sizeof path, "pub.lcmlog");
  snprintf(url, sizeof url, "file://%s?mode=w", path);
  tsk_lcm_publisher* pub = (tsk_lcm_publisher*)0x1;
  CHECK(tsk_lcm_publisher_new(url, "T_", 64, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_new(url, NULL, 64, &pub) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_new(url, "T_", 0, &pub) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_lcm_publisher_new(url, "T_", TSK_LCM_MAX_QUEUE + 1, &pub) == TSK_ERR_SIZE_MISMATCH);
  char long_prefix[80];
  memset(long_prefix, 'A', 60);
  long_prefix[60] = 0; /* + "CONTROLLER_STATUS" > 63 bytes */
  CHECK(tsk_lcm_publisher_new(url, long_prefix, 64, &pub) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_lcm_publisher_new(url, "\xff\xfe", 64, &pub) == TSK_ERR_INVALID_UTF8);
  CHECK(tsk_lcm_publisher_new("nonsense-provider://x", "T_", 64, &pub) == TSK_ERR_LCM);
  CHECK(pub == (tsk_lcm_publisher*)0x1); /* outputs untouched on failure */
  size_t msg_len = 0;
  CHECK(tsk_last_error_message(NULL, 0, &msg_len) == TSK_OK && msg_len > 0);

  CHECK(tsk_lcm_publisher_new(url, "T_", 64, &pub) == TSK_OK);
  tsk_control_input in;
  tsk_control_output out;
  step(0, &in, &out);
  CHECK(tsk_lcm_publisher_push_control(NULL, 1, &in, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_push_control(pub, 1, NULL, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_push_control(pub, 1, &in, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_push_controller(pub, 1, NULL, &in, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_push_controller(NULL, 1, NULL, &in, &out) == TSK_ERR_NULL_POINTER);
  /* the publisher thread moves to the caller's CPU (-1) or a given one; bad CPUs are refused */
  CHECK(tsk_lcm_publisher_pin_cpu(NULL, 0) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_pin_cpu(pub, -1) == TSK_OK && tsk_lcm_publisher_pin_cpu(pub, 0) == TSK_OK);
  CHECK(tsk_lcm_publisher_pin_cpu(pub, -2) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_publisher_pin_cpu(pub, 1 << 20) == TSK_ERR_INVALID_PARAMETER);
  for (int i = 0; i < 10; ++i) {
    step(i, &in, &out);
    tsk_status s = tsk_lcm_publisher_push_control(pub, 1700000000000000LL + i * 1000, &in, &out);
    if (s != TSK_OK) CHECK(tsk_lcm_publisher_flush(pub, 5000) == TSK_OK); /* never expected with 64 slots */
    CHECK(s == TSK_OK);
  }
  CHECK(tsk_lcm_publisher_flush(NULL, 10) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_flush(pub, -1) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_publisher_flush(pub, TSK_LCM_MAX_TIMEOUT_MS + 1) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_publisher_flush(pub, 10000) == TSK_OK);
  tsk_lcm_stats st;
  CHECK(tsk_lcm_publisher_stats(NULL, &st) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_stats(pub, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_publisher_stats(pub, &st) == TSK_OK);
  CHECK(st.queued == 30 && st.published == 30 && st.dropped == 0 && st.failed == 0);
  tsk_lcm_publisher_free(pub);
  tsk_lcm_publisher_free(NULL);

  /* read back */
  tsk_lcm_log* log = NULL;
  CHECK(tsk_lcm_log_open_read(NULL, &log) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_open_read(path, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_open_read("no/such/dir/x.lcmlog", &log) == TSK_ERR_IO);
  CHECK(tsk_lcm_log_open_read(path, &log) == TSK_OK);
  char ch[64];
  uint8_t data[1024];
  size_t ch_len = 0, data_len = 0;
  int64_t ts = 0;
  CHECK(tsk_lcm_log_read_next(NULL, ch, sizeof ch, &ch_len, &ts, data, sizeof data, &data_len) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_read_next(log, NULL, sizeof ch, &ch_len, &ts, data, sizeof data, &data_len) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_read_next(log, ch, sizeof ch, NULL, &ts, data, sizeof data, &data_len) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_read_next(log, ch, sizeof ch, &ch_len, NULL, data, sizeof data, &data_len) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_read_next(log, ch, sizeof ch, &ch_len, &ts, NULL, sizeof data, &data_len) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_read_next(log, ch, sizeof ch, &ch_len, &ts, data, sizeof data, NULL) == TSK_ERR_NULL_POINTER);
  /* short buffers: sizes reported, the event kept */
  CHECK(tsk_lcm_log_read_next(log, ch, 4, &ch_len, &ts, data, sizeof data, &data_len) == TSK_ERR_LCM_BUFFER_TOO_SMALL);
  CHECK(ch_len == strlen("T_ROBOT_STATE") && data_len == ROBOT_STATE_SIZE);
  CHECK(tsk_lcm_log_read_next(log, ch, sizeof ch, &ch_len, &ts, data, 100, &data_len) == TSK_ERR_LCM_BUFFER_TOO_SMALL);
  CHECK(tsk_lcm_log_read_next(log, ch, sizeof ch, &ch_len, &ts, NULL, 0, &data_len) == TSK_ERR_LCM_BUFFER_TOO_SMALL);
  int n = 0, states = 0, statuses_seen = 0, wrenches = 0;
  tsk_status s;
  while ((s = tsk_lcm_log_read_next(log, ch, sizeof ch, &ch_len, &ts, data, sizeof data, &data_len)) == TSK_OK) {
    CHECK(strlen(ch) == ch_len);
    if (strcmp(ch, "T_ROBOT_STATE") == 0) {
      CHECK(data_len == ROBOT_STATE_SIZE);
      int64_t utime = (int64_t)be64(data + 8);
      int i = (int)((utime - 1700000000000000LL) / 1000);
      CHECK(utime == 1700000000000000LL + states * 1000 && i == states);
      CHECK(bef64(data + 16 + 8 * 3) == 0.1 * 3 + 0.001 * i);    /* q[3] */
      CHECK(bef64(data + 16 + 8 * (28 + 2)) == -2.0);            /* tau_j_d[2] */
      CHECK(isnan(bef64(data + 16 + 8 * 21)));                    /* tau_j: not measured */
      CHECK(bef64(data + 16 + 8 * (42 + 12)) == 0.4);             /* O_T_EE[12] = x */
      CHECK(bef64(data + 16 + 8 * (42 + 16 + 2)) == -5.0);        /* O_F_ext_hat_K[2] */
      CHECK(data[16 + 8 * 64] == 2);                              /* MODE_CARTESIAN_IMPEDANCE */
      CHECK(data[data_len - 1] == 2);                             /* SAFETY_TORQUE_SATURATED */
      ++states;
    } else if (strcmp(ch, "T_CONTROLLER_STATUS") == 0) {
      ++statuses_seen;
      CHECK((int64_t)be64(data + 8 + 8 + 4) == statuses_seen); /* cycles */
    } else if (strcmp(ch, "T_WRENCH") == 0) {
      ++wrenches;
      CHECK(memcmp(data + 16, "\0\0\0\5base", 9) == 0); /* string: u32 length with NUL, bytes */
    }
    ++n;
  }
  CHECK(s == TSK_ERR_LCM_END_OF_LOG);
  CHECK(n == 30 && states == 10 && statuses_seen == 10 && wrenches == 10);
  /* a read log refuses writes */
  CHECK(tsk_lcm_log_write(log, "X", 0, data, 16, 1) == TSK_ERR_INVALID_PARAMETER);
  tsk_lcm_log_free(log);
  tsk_lcm_log_free(NULL);
  remove(path);
}

static void writer_and_subscriber(void) {
  char path[4200], url[4300];
  path_in_dir(path, sizeof path, "targets.lcmlog");
  tsk_lcm_log* log = NULL;
  CHECK(tsk_lcm_log_open_write(NULL, &log) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_open_write(path, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_open_write("no/such/dir/x.lcmlog", &log) == TSK_ERR_IO);
  CHECK(tsk_lcm_log_open_write(path, &log) == TSK_OK);
  uint8_t buf[512];
  size_t len = encode_target(buf, CARTESIAN_TARGET_FP, 1000, 0.5, 800.0);
  CHECK(len == 8 + 8 + 25 * 8 + 1);
  CHECK(tsk_lcm_log_write(NULL, "TARGET", 1, buf, len, 0) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_write(log, NULL, 1, buf, len, 0) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_write(log, "TARGET", 1, NULL, len, 0) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_log_write(log, "TARGET", 1, buf, 0, 0) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_lcm_log_write(log, "TARGET", 1, buf, (size_t)TSK_LCM_MAX_MESSAGE + 1, 0) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_lcm_log_write(log, "", 1, buf, len, 0) == TSK_ERR_SIZE_MISMATCH);
  uint8_t junk[16] = {1, 2, 3, 4, 5, 6, 7, 8};
  CHECK(tsk_lcm_log_write(log, "TARGET", 1, junk, sizeof junk, 0) == TSK_ERR_LCM_DECODE);
  /* events: a valid target, a truncated one, a NaN one, one of a foreign type (any_type) */
  CHECK(tsk_lcm_log_write(log, "TARGET", 10, buf, len, 0) == TSK_OK);
  CHECK(tsk_lcm_log_write(log, "TARGET", 11, buf, len - 3, 0) == TSK_OK);
  uint8_t nan_buf[512];
  size_t nan_len = encode_target(nan_buf, CARTESIAN_TARGET_FP, 2000, NAN, 800.0);
  CHECK(tsk_lcm_log_write(log, "TARGET", 12, nan_buf, nan_len, 0) == TSK_OK);
  CHECK(tsk_lcm_log_write(log, "TARGET", 13, junk, sizeof junk, 1) == TSK_OK);
  CHECK(tsk_lcm_log_write(log, "OTHER", 14, buf, len, 0) == TSK_OK);
  /* a write log refuses reads */
  char ch[64];
  uint8_t data[64];
  size_t cl, dl;
  int64_t ts;
  CHECK(tsk_lcm_log_read_next(log, ch, sizeof ch, &cl, &ts, data, sizeof data, &dl) == TSK_ERR_INVALID_PARAMETER);
  tsk_lcm_log_free(log);

  snprintf(url, sizeof url, "file://%s?speed=0", path);
  tsk_lcm_target_subscriber* sub = (tsk_lcm_target_subscriber*)0x1;
  CHECK(tsk_lcm_target_subscriber_new(url, "TARGET", NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_target_subscriber_new(url, NULL, &sub) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_target_subscriber_new(url, "", &sub) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_lcm_target_subscriber_new("nonsense-provider://x", "TARGET", &sub) == TSK_ERR_LCM);
  CHECK(sub == (tsk_lcm_target_subscriber*)0x1);
  CHECK(tsk_lcm_target_subscriber_new(url, "TARGET", &sub) == TSK_OK);
  tsk_lcm_target t;
  double age = -1;
  uint64_t rejected = 99;
  CHECK(tsk_lcm_target_subscriber_poll(NULL, 0, &t, &age, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_target_subscriber_poll(sub, 0, NULL, &age, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_target_subscriber_poll(sub, 0, &t, NULL, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_lcm_target_subscriber_poll(sub, -1, &t, &age, NULL) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_lcm_target_subscriber_poll(sub, TSK_LCM_MAX_TIMEOUT_MS + 1, &t, &age, NULL) == TSK_ERR_INVALID_PARAMETER);
  /* replay the whole log (each poll handles everything pending) */
  tsk_status s = TSK_ERR_LCM_NO_MESSAGE;
  for (int i = 0; i < 50 && (s == TSK_ERR_LCM_NO_MESSAGE || rejected < 3); ++i) s = tsk_lcm_target_subscriber_poll(sub, 100, &t, &age, &rejected);
  if (s != TSK_OK) fprintf(stderr, "poll: %d (%s), rejected %llu\n", (int)s, tsk_status_str(s), (unsigned long long)rejected);
  CHECK(s == TSK_OK);
  CHECK(rejected == 3); /* truncated, NaN, foreign type */
  CHECK(t.utime == 1000 && t.position[0] == 0.5 && t.position[1] == 0.1 && t.orientation[0] == 1.0);
  CHECK(t.twist[5] == 0.02 && t.override_stiffness == 1 && t.stiffness[0] == 800.0 && t.stiffness[5] == 500.0);
  /* utime 1000 µs after the epoch: decades old by the wall clock */
  CHECK(age > 1e9);
  tsk_lcm_target_subscriber_free(sub);
  tsk_lcm_target_subscriber_free(NULL);
  remove(path);
}

int main(void) {
  if (!getcwd(g_dir, sizeof g_dir)) return 2;
  const char* tmp = getenv("TMPDIR");
  if (tmp && *tmp == '/') snprintf(g_dir, sizeof g_dir, "%s", tmp);
  statuses();
  publisher_and_reader();
  writer_and_subscriber();
  return tsk_check_summary();
}
