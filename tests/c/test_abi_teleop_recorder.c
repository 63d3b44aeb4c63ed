/* C ABI contract test, demonstration recorder: a rig run (the hand moving the follower 3 cm
 * along x in free space) recorded between a debounced button press and a second press, written
 * as CSV and as an LCM log; the CSV rows equal the rig samples pushed (read back with strtod),
 * the log holds one demonstration_sample_t per row plus one teleop_state_t per row, and bad
 * inputs give the documented status. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsk_check.h"

int main(void) {
  tsk_teleop_recorder* r = NULL;
  CHECK(tsk_teleop_recorder_new(0, &r) == TSK_ERR_INVALID_PARAMETER && r == NULL);
  CHECK(tsk_teleop_recorder_new((size_t)1 << 40, &r) == TSK_ERR_INVALID_PARAMETER && r == NULL);
  CHECK(tsk_teleop_recorder_new(3000, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_recorder_new(3000, &r) == TSK_OK && r != NULL);
  tsk_teleop_rig_config cfg;
  CHECK(tsk_teleop_rig_config_default(&cfg) == TSK_OK);
  cfg.wall_depth = 0.5;
  tsk_teleop_rig* rig = NULL;
  CHECK(tsk_teleop_rig_new(&cfg, &rig) == TSK_OK);
  tsk_teleop_sample s, first, last;
  memset(&first, 0, sizeof first);
  const double zero[3] = {0, 0, 0};
  bool recording = true, stored = true;
  size_t rows = 99;
  uint64_t dropped = 99;
  int pushed = 0;
  for (int k = 0; k < 2500; k++) {
    double t = k * 1e-3, sm = fmin(fmax((t - 0.2) / 1.5, 0.0), 1.0);
    double hand[3] = {0.03 * sm * sm * sm * (10 - 15 * sm + 6 * sm * sm), 0, 0};
    CHECK(tsk_teleop_rig_step(rig, hand, zero, 1, &s) == TSK_OK);
    /* the record button: pressed at 0.1 s with a contact bounce at 0.12 s, pressed again at 2.1 s */
    int pressed = (k >= 100 && k < 110) || (k >= 120 && k < 130) || (k >= 2100 && k < 2200);
    CHECK(tsk_teleop_recorder_button(r, (tsk_bool)pressed, t) == TSK_OK);
    CHECK(tsk_teleop_recorder_push_sample(r, &s, &stored) == TSK_OK);
    if (stored) {
      if (pushed == 0) first = s;
      last = s;
      pushed++;
    }
  }
  CHECK(tsk_teleop_recorder_status(r, &recording, &rows, &dropped) == TSK_OK);
  CHECK(!recording && rows == 2000 && (int)rows == pushed && dropped == 0);
  CHECK(last.follower_position[0] - first.follower_position[0] > 0.02); /* it moved ≈ 3 cm */
  CHECK(tsk_teleop_recorder_button(r, 1, NAN) == TSK_ERR_NON_FINITE);
  CHECK(tsk_teleop_recorder_status(NULL, &recording, NULL, NULL) == TSK_ERR_NULL_POINTER);

  /* a caller-filled row with a zero quaternion is refused */
  tsk_teleop_recorder* r2 = NULL;
  CHECK(tsk_teleop_recorder_new(4, &r2) == TSK_OK && tsk_teleop_recorder_start(r2) == TSK_OK);
  tsk_teleop_record_row row;
  memset(&row, 0, sizeof row);
  row.leader_orientation[0] = 1.0;
  CHECK(tsk_teleop_recorder_push(r2, &row, &stored) == TSK_ERR_NON_FINITE);
  row.follower_orientation[0] = 2.0; /* normalised */
  row.follower_wrench[2] = NAN;
  stored = true;
  CHECK(tsk_teleop_recorder_push(r2, &row, &stored) == TSK_ERR_NON_FINITE && stored); /* output untouched on error */
  row.follower_wrench[2] = 1.0;
  stored = false;
  CHECK(tsk_teleop_recorder_push(r2, &row, &stored) == TSK_OK && stored);
  CHECK(tsk_teleop_recorder_push(NULL, &row, &stored) == TSK_ERR_NULL_POINTER);
  /* stop: no more rows are stored, the stored one is kept */
  CHECK(tsk_teleop_recorder_stop(r2) == TSK_OK);
  stored = true;
  CHECK(tsk_teleop_recorder_push(r2, &row, &stored) == TSK_OK && !stored);
  size_t rows2 = 0;
  CHECK(tsk_teleop_recorder_status(r2, &recording, &rows2, NULL) == TSK_OK && !recording && rows2 == 1);
  CHECK(tsk_teleop_recorder_stop(NULL) == TSK_ERR_NULL_POINTER);
  tsk_teleop_recorder_free(r2);

  /* CSV: the first data row is the first stored sample, time 0 */
  const char* csv = "c_abi_teleop_recorder.csv";
  CHECK(tsk_teleop_recorder_write_csv(r, csv) == TSK_OK);
  CHECK(tsk_teleop_recorder_write_csv(r, "/nonexistent-dir/x.csv") == TSK_ERR_IO);
  FILE* f = fopen(csv, "r");
  CHECK(f != NULL);
  if (f) {
    char line[4096];
    CHECK(fgets(line, sizeof line, f) && strncmp(line, "t,x,y,z,qw,qx,qy,qz,", 20) == 0);
    CHECK(fgets(line, sizeof line, f) != NULL);
    char* p = line;
    double v[8];
    for (int i = 0; i < 8; i++) { v[i] = strtod(p, &p); if (*p == ',') p++; }
    CHECK(v[0] == 0.0);
    CHECK(fabs(v[1] - first.follower_position[0]) < 1e-9 && fabs(v[3] - first.follower_position[2]) < 1e-9);
    CHECK(fabs(fabs(v[4]) - fabs(first.follower_orientation[0])) < 1e-11);
    int n = 1;
    while (fgets(line, sizeof line, f)) n++;
    CHECK(n == 2000);
    fclose(f);
    remove(csv);
  }
  /* LCM log: 2000 samples + 2000 leader states */
  size_t events = 0;
  const char* log = "c_abi_teleop_recorder.lcmlog";
  CHECK(tsk_teleop_recorder_write_lcm_log(r, log, "TELEOP_DEMO", "TELEOP_LEADER", 3, 1700000000000000LL, &events) == TSK_OK);
  CHECK(events == 4000);
  CHECK(tsk_teleop_recorder_write_lcm_log(r, log, "", NULL, 3, 0, &events) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_teleop_recorder_write_lcm_log(r, log, NULL, NULL, 3, 0, &events) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_teleop_recorder_write_lcm_log(r, "/nonexistent-dir/x.lcmlog", "D", NULL, 3, 0, &events) == TSK_ERR_LCM);
  f = fopen(log, "rb");
  CHECK(f != NULL);
  if (f) {
    /* the first event starts with the eventlog sync word 0xEDA1DA01 */
    unsigned char sync[4] = {0};
    CHECK(fread(sync, 1, 4, f) == 4 && sync[0] == 0xED && sync[1] == 0xA1 && sync[2] == 0xDA && sync[3] == 0x01);
    fclose(f);
    remove(log);
  }
  tsk_teleop_rig_free(rig);
  tsk_teleop_recorder_free(r);
  tsk_teleop_recorder_free(NULL);
  return tsk_check_summary();
}
