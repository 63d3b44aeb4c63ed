// C++ wrapper, LCM: what teleskill's publishers write is read by liblcm's own C++ log reader
// (lcm::LogFile) and decoded by lcm-gen's C++ types of lcm_types/ (generated at build time by
// lcm_wrap_types) — a codec and a reader nobody here wrote; what lab code publishes through liblcm
// (lcm::LCM with lcm-gen types) reaches teleskill's target and teleop subscribers; LcmLog reads and
// writes lcm-gen messages; the *_or_throw calls throw teleskill::Error with the status.
#include <lcm/lcm-cpp.hpp>
#include <teleskill/teleskill.hpp>

#include <teleskill/cartesian_target_t.hpp>
#include <teleskill/controller_status_t.hpp>
#include <teleskill/robot_state_t.hpp>
#include <teleskill/teleop_state_t.hpp>
#include <teleskill/wrench_t.hpp>

#include <sys/time.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "tsk_check.h"

namespace {

std::string scratch(const char* name) {
  const char* tmp = std::getenv("TMPDIR");
  std::string dir = (tmp && *tmp == '/') ? tmp : "/tmp";
  return dir + "/tsk_cpp_lcm_" + std::to_string(getpid()) + "_" + name;
}

int64_t now_us() {
  timeval tv;
  gettimeofday(&tv, nullptr);
  return static_cast<int64_t>(tv.tv_sec) * 1000000 + tv.tv_usec;
}

/// Every event of a log, read by liblcm's C++ LogFile.
std::map<std::string, std::vector<std::vector<uint8_t>>> read_with_liblcm(const std::string& path) {
  std::map<std::string, std::vector<std::vector<uint8_t>>> by;
  lcm::LogFile log(path, "r");
  CHECK(log.good());
  while (const lcm::LogEvent* e = log.readNextEvent()) {
    const auto* d = static_cast<const uint8_t*>(e->data);
    by[e->channel].emplace_back(d, d + e->datalen);
  }
  return by;
}

template <class Msg>
Msg decode(const std::vector<uint8_t>& bytes) {
  Msg m;
  CHECK(m.decode(bytes.data(), 0, static_cast<int>(bytes.size())) == static_cast<int>(bytes.size()));
  return m;
}

const double Q0[7] = {0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785};

void robot_publisher() {
  const std::string path = scratch("robot.lcmlog");
  auto pub = teleskill::LcmRobotPublisher::create_or_throw("file://" + path + "?mode=w", "CPP_", 512, 1e-3);
  tsk_model* fr3 = nullptr;
  CHECK(tsk_model_new_fr3(&fr3) == TSK_OK);
  tsk_robot* core = nullptr;
  CHECK(tsk_robot_new(fr3, nullptr, nullptr, &core) == TSK_OK);
  tsk_simulator* sim = nullptr;
  CHECK(tsk_simulator_new(fr3, Q0, 7, -10.0, &sim) == TSK_OK);
  const int n = 60;
  std::vector<tsk_robot_state> fed(n);
  std::vector<tsk_robot_output> outs(n);
  for (int k = 0; k < n; ++k) {
    tsk_robot_state& s = fed[k];
    std::memset(&s, 0, sizeof s);
    double w[6];
    CHECK(tsk_simulator_state(sim, s.q, s.dq, &s.time, w) == TSK_OK);
    CHECK(tsk_simulator_tip_pose(sim, s.O_T_EE, 16) == TSK_OK);
    for (int j = 0; j < 7; ++j) s.tau_J[j] = 0.25 * j - 0.001 * k;
    s.O_F_ext_hat_K[0] = 0.02 * k;
    if (k == 0) CHECK(tsk_robot_start(core, &s) == TSK_OK);
    CHECK(tsk_robot_step(core, &s, &outs[k]) == TSK_OK);
    CHECK(pub.push(1700000000000000LL + k, s, outs[k]) == TSK_OK);
    CHECK(tsk_simulator_step(sim, outs[k].tau, 7) == TSK_OK);
  }
  pub.flush_or_throw(5000);
  teleskill::LcmStats st{};
  CHECK(pub.stats(st) == TSK_OK && st.published == 3u * n && st.dropped == 0 && st.failed == 0);
  pub = teleskill::LcmRobotPublisher();  // joins the publisher thread, closes the log

  auto by = read_with_liblcm(path);
  CHECK(by["CPP_ROBOT_STATE"].size() == static_cast<size_t>(n) && by["CPP_CONTROLLER_STATUS"].size() == static_cast<size_t>(n) &&
        by["CPP_WRENCH"].size() == static_cast<size_t>(n));
  double max_s = 0.0;
  for (int k = 0; k < n && k < static_cast<int>(by["CPP_ROBOT_STATE"].size()); ++k) {
    auto rs = decode<teleskill::robot_state_t>(by["CPP_ROBOT_STATE"][k]);
    auto cs = decode<teleskill::controller_status_t>(by["CPP_CONTROLLER_STATUS"][k]);
    auto w = decode<teleskill::wrench_t>(by["CPP_WRENCH"][k]);
    CHECK(rs.utime == 1700000000000000LL + k && cs.utime == rs.utime && w.utime == rs.utime);
    bool same = true;
    for (int j = 0; j < 7; ++j)
      same = same && rs.q[j] == fed[k].q[j] && rs.dq[j] == fed[k].dq[j] && rs.tau_j[j] == fed[k].tau_J[j] && rs.tau_j_d[j] == outs[k].tau[j];
    for (int j = 0; j < 16; ++j) same = same && rs.o_t_ee[j] == fed[k].O_T_EE[j];
    CHECK(same);
    CHECK(rs.controller_mode == teleskill::robot_state_t::MODE_CARTESIAN_IMPEDANCE);
    CHECK(w.frame_id == "base" && w.raw[0] == 0.02 * k && w.filtered[0] == 0.02 * k);
    const double secs = static_cast<double>(outs[k].compute_ns) * 1e-9;
    max_s = std::fmax(max_s, secs);
    CHECK(cs.cycles == k + 1 && cs.compute_time_last == secs && cs.compute_time_max == max_s);
    CHECK(secs > 0.0 && secs < 0.5 && cs.dropped_messages == 0);
  }
  tsk_simulator_free(sim);
  tsk_robot_free(core);
  tsk_model_free(fr3);
  unlink(path.c_str());
}

void controller_publisher() {
  const std::string path = scratch("ctrl.lcmlog");
  teleskill::LcmPublisher pub;
  CHECK(teleskill::LcmPublisher::create("file://" + path + "?mode=w", "C_", 64, pub) == TSK_OK && pub);
  tsk_control_input in{};
  tsk_control_output out{};
  for (int j = 0; j < 7; ++j) {
    in.q[j] = 0.1 * j;
    out.tau[j] = -0.5 * j;
  }
  in.mode = TSK_MODE_IMPEDANCE;
  out.orientation[0] = 1.0;
  CHECK(pub.push_control(42, in, out) == TSK_OK);
  CHECK(pub.pin_cpu(-1) == TSK_OK && pub.pin_cpu(-5) == TSK_ERR_INVALID_PARAMETER);
  pub.flush_or_throw();
  pub = teleskill::LcmPublisher();
  auto by = read_with_liblcm(path);
  CHECK(by["C_ROBOT_STATE"].size() == 1);
  if (by["C_ROBOT_STATE"].size() == 1) {
    auto rs = decode<teleskill::robot_state_t>(by["C_ROBOT_STATE"][0]);
    CHECK(rs.utime == 42 && rs.q[3] == 0.1 * 3 && rs.tau_j_d[6] == -3.0);
  }
  unlink(path.c_str());
}

void published_through_liblcm() {
  // lab code: lcm-gen types published with its own lcm::LCM (here into a log through liblcm's file:// provider)
  const std::string path = scratch("lab.lcmlog");
  const int64_t t = now_us() - 1500000;
  {
    lcm::LCM lc("file://" + path + "?mode=w");
    CHECK(lc.good());
    teleskill::cartesian_target_t target{};
    target.utime = t;
    target.position[0] = 0.45, target.position[1] = -0.1, target.position[2] = 0.3;
    target.orientation[0] = 0.0, target.orientation[1] = 1.0;
    target.twist[2] = 0.05;
    target.override_stiffness = 1;
    for (int i = 0; i < 6; ++i) target.stiffness[i] = 100.0 * (i + 1);
    CHECK(lc.publish("LAB_TARGET", &target) == 0);
    teleskill::teleop_state_t teleop{};
    teleop.utime = t + 1;
    teleop.leader_position[0] = 0.01, teleop.leader_position[1] = 0.02, teleop.leader_position[2] = 0.03;
    teleop.leader_orientation[0] = 1.0;
    teleop.buttons = teleskill::teleop_state_t::BUTTON_SECONDARY;
    teleop.clutch_engaged = 1;
    teleop.force_feedback[2] = -1.25;
    teleop.mode = teleskill::teleop_state_t::MODE_RATE;
    CHECK(lc.publish("LAB_TELEOP", &teleop) == 0);
  }
  const std::string url = "file://" + path + "?speed=0";
  auto targets = teleskill::LcmTargetSubscriber::create_or_throw(url, "LAB_TARGET");
  tsk_lcm_target tg{};
  double age = 0.0;
  uint64_t rejected = 99;
  tsk_status s = TSK_ERR_LCM_NO_MESSAGE;
  for (int i = 0; i < 50 && s == TSK_ERR_LCM_NO_MESSAGE; ++i) s = targets.poll(100, tg, age, rejected);
  CHECK(s == TSK_OK && rejected == 0);
  CHECK(tg.utime == t && tg.position[0] == 0.45 && tg.position[1] == -0.1 && tg.orientation[1] == 1.0 && tg.twist[2] == 0.05);
  CHECK(tg.override_stiffness == 1 && tg.stiffness[5] == 600.0 && age >= 1.5);
  auto teleops = teleskill::LcmTeleopSubscriber::create_or_throw(url, "LAB_TELEOP");
  tsk_lcm_teleop_state ts{};
  tsk_lcm_message_age ages{};
  s = TSK_ERR_LCM_NO_MESSAGE;
  for (int i = 0; i < 50 && s == TSK_ERR_LCM_NO_MESSAGE; ++i) s = teleops.poll(100, ts, ages, rejected);
  CHECK(s == TSK_OK && rejected == 0);
  CHECK(ts.utime == t + 1 && ts.leader_position[2] == 0.03 && ts.buttons == 2 && ts.clutch_engaged == 1 && ts.force_feedback[2] == -1.25 &&
        ts.mode == 2);
  CHECK(ages.since_sent >= 1.5 && ages.since_received >= 0.0);
  unlink(path.c_str());
}

void log_messages() {
  const std::string path = scratch("msgs.lcmlog");
  {
    auto log = teleskill::LcmLog::open_write_or_throw(path);
    teleskill::wrench_t w{};
    w.utime = 7;
    w.frame_id = "sensor ü";  // UTF-8
    for (int i = 0; i < 6; ++i) w.raw[i] = 0.5 * i;
    w.covariance_diagonal[0] = NAN;
    CHECK(log.write_message("W", 1234, w) == TSK_OK);
    const uint8_t junk[12] = {1, 2, 3};
    CHECK(log.write("W", 1235, junk, sizeof junk) == TSK_ERR_LCM_DECODE);  // not a teleskill type
  }
  auto by = read_with_liblcm(path);
  CHECK(by["W"].size() == 1);
  auto read = teleskill::LcmLog::open_read_or_throw(path);
  teleskill::LcmEvent e;
  CHECK(read.read_next(e) == TSK_OK && e.channel == "W" && e.timestamp_us == 1234 && e.data == by["W"][0]);
  teleskill::wrench_t back;
  CHECK(teleskill::LcmLog::read_message(e, back) == TSK_OK);
  CHECK(back.frame_id == "sensor ü" && back.raw[5] == 2.5 && std::isnan(back.covariance_diagonal[0]));
  teleskill::robot_state_t wrong;
  CHECK(teleskill::LcmLog::read_message(e, wrong) == TSK_ERR_LCM_DECODE);
  CHECK(read.read_next(e) == TSK_ERR_LCM_END_OF_LOG);
  unlink(path.c_str());
}

void errors_throw() {
  bool threw = false;
  try {
    teleskill::LcmRobotPublisher::create_or_throw("file:///nonexistent-dir/x.lcmlog?mode=w", std::string(60, 'P'));
  } catch (const teleskill::Error& e) {
    threw = e.status() == TSK_ERR_SIZE_MISMATCH;
  }
  CHECK(threw);
  threw = false;
  try {
    teleskill::LcmTeleopSubscriber::create_or_throw("nonsense-provider://x", "T");
  } catch (const teleskill::Error& e) {
    threw = e.status() == TSK_ERR_LCM;
  }
  CHECK(threw);
  teleskill::LcmRobotPublisher p;
  CHECK(teleskill::LcmRobotPublisher::create("", "T_", 8, 0.0, p) == TSK_ERR_INVALID_PARAMETER && !p);
  tsk_robot_state s{};
  tsk_robot_output o{};
  CHECK(p.push(0, s, o) == TSK_ERR_NULL_POINTER);  // an empty handle: refused, no crash
}

}  // namespace

int main() {
  robot_publisher();
  controller_publisher();
  published_through_liblcm();
  log_messages();
  errors_throw();
  return tsk_check_summary();
}
