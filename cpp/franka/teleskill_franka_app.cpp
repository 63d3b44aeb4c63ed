// teleskill-franka: runs a teleskill mode on a Franka (Panda or FR3) through libfranka.
//
//   teleskill-franka --robot IP [--arm fr3|panda] [--mode hold|impedance|skill|lcm] [--config FILE]
//                    [--target dx,dy,dz[,angle_z_deg]] [--skill SKILL.json] [--duration S]
//                    [--realtime enforce|ignore] [--recover] [--tcp]
//                    [--lcm-url URL] [--lcm-targets CHANNEL] [--lcm-prefix PREFIX]
//
// --mode lcm follows cartesian_target_t messages (absolute poses in the base frame) received on
// --lcm-targets (default TSK_TARGET) as a teleoperation follower: the core's watchdog holds the pose
// when targets stop. --lcm-prefix publishes every cycle's robot_state_t, controller_status_t and
// wrench_t on <PREFIX>ROBOT_STATE / CONTROLLER_STATUS / WRENCH. --lcm-url: liblcm's URL (default
// LCM_DEFAULT_URL, else LCM's default).
//
// --target is relative to the start pose (base axes [m], a rotation about base z [deg]);
// --skill plays a file written by `teleskill dmp fit` from the current pose by the skill's
// displacement. --config is a text file of `key = v1 v2 …` lines (stiffness, damping_ratio,
// integral_gain, integral_limit: 6 values; tau_rate_max, ramp_down_time: 1 value).
#include "teleskill_franka.hpp"

#include <franka/exception.h>
#include <franka/robot.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

// The newest LCM target, handed from the receiving thread to the control callback without locks
// (a sequence lock: odd while being written). The callback never blocks on it.
struct TargetSlot {
  std::atomic<uint64_t> seq{0};
  double position[3] = {0, 0, 0};
  double orientation[4] = {1, 0, 0, 0};
  void store(const tsk_lcm_target& t) {
    seq.fetch_add(1, std::memory_order_acq_rel);
    for (int i = 0; i < 3; ++i) position[i] = t.position[i];
    for (int i = 0; i < 4; ++i) orientation[i] = t.orientation[i];
    seq.fetch_add(1, std::memory_order_release);
  }
  // Copies the target when one newer than `seen` is complete; false otherwise.
  bool load(uint64_t& seen, double* p, double* q) const {
    const uint64_t a = seq.load(std::memory_order_acquire);
    if ((a & 1) || a == seen) return false;
    for (int i = 0; i < 3; ++i) p[i] = position[i];
    for (int i = 0; i < 4; ++i) q[i] = orientation[i];
    std::atomic_thread_fence(std::memory_order_acquire);
    if (seq.load(std::memory_order_relaxed) != a) return false;
    seen = a;
    return true;
  }
};

int usage(const char* why) {
  std::fprintf(stderr, "teleskill-franka: %s\nusage: teleskill-franka --robot IP [--arm fr3|panda] [--mode hold|impedance|skill] "
               "[--config FILE] [--target dx,dy,dz[,deg_z]] [--skill FILE] [--duration S] [--realtime enforce|ignore] "
               "[--recover] [--tcp] [--lcm-url URL] [--lcm-targets CHANNEL] [--lcm-prefix PREFIX]\n", why);
  return 2;
}

std::vector<double> numbers(const std::string& text, char sep) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, sep)) {
    if (item.empty()) continue;
    char* end = nullptr;
    double x = std::strtod(item.c_str(), &end);
    if (end == item.c_str() || !std::isfinite(x)) return {};
    v.push_back(x);
  }
  return v;
}

bool apply_config(const std::string& path, tsk_controller_config* cfg) {
  std::ifstream in(path);
  if (!in) return false;
  std::string line;
  while (std::getline(in, line)) {
    auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    std::string key = line.substr(0, eq);
    key.erase(key.find_last_not_of(" \t") + 1);
    key.erase(0, key.find_first_not_of(" \t"));
    std::vector<double> v = numbers(line.substr(eq + 1), ' ');
    auto six = [&](double* dst) {
      if (v.size() != 6) return false;
      for (int i = 0; i < 6; ++i) dst[i] = v[i];
      return true;
    };
    bool ok = false;
    if (key == "stiffness") ok = six(cfg->impedance.stiffness);
    else if (key == "damping_ratio") ok = six(cfg->impedance.damping_ratio);
    else if (key == "integral_gain") ok = six(cfg->impedance.integral_gain);
    else if (key == "integral_limit") ok = six(cfg->impedance.integral_limit);
    else if (key == "tau_rate_max" && v.size() == 1) ok = (cfg->safety.tau_rate_max = v[0], true);
    else if (key == "ramp_down_time" && v.size() == 1) ok = (cfg->safety.ramp_down_time = v[0], true);
    if (!ok) {
      std::fprintf(stderr, "teleskill-franka: %s: bad line '%s'\n", path.c_str(), line.c_str());
      return false;
    }
  }
  return true;
}

// Unit quaternion (w, x, y, z) of the rotation block of a 4×4 column-major pose (Shepperd's
// method: the largest of w², x², y², z² picks the branch, so 180° rotations are exact too).
void quat_from_column_major(const double* m, double* q) {
  const double r00 = m[0], r11 = m[5], r22 = m[10], r01 = m[4], r10 = m[1], r02 = m[8], r20 = m[2], r12 = m[9], r21 = m[6];
  const double tr = r00 + r11 + r22;
  if (tr >= r00 && tr >= r11 && tr >= r22) {
    const double s = 2 * std::sqrt(1 + tr);
    q[0] = s / 4, q[1] = (r21 - r12) / s, q[2] = (r02 - r20) / s, q[3] = (r10 - r01) / s;
  } else if (r00 >= r11 && r00 >= r22) {
    const double s = 2 * std::sqrt(1 + r00 - r11 - r22);
    q[0] = (r21 - r12) / s, q[1] = s / 4, q[2] = (r01 + r10) / s, q[3] = (r02 + r20) / s;
  } else if (r11 >= r22) {
    const double s = 2 * std::sqrt(1 + r11 - r00 - r22);
    q[0] = (r02 - r20) / s, q[1] = (r01 + r10) / s, q[2] = s / 4, q[3] = (r12 + r21) / s;
  } else {
    const double s = 2 * std::sqrt(1 + r22 - r00 - r11);
    q[0] = (r10 - r01) / s, q[1] = (r02 + r20) / s, q[2] = (r12 + r21) / s, q[3] = s / 4;
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string ip, arm = "fr3", mode = "hold", config, skill_path, realtime = "enforce";
  std::string lcm_url, lcm_targets = "TSK_TARGET", lcm_prefix;
  std::vector<double> target;
  double duration = 10.0;
  bool recover = false, tcp = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto value = [&]() -> std::string { return i + 1 < argc ? argv[++i] : std::string(); };
    if (a == "--robot") ip = value();
    else if (a == "--arm") arm = value();
    else if (a == "--mode") mode = value();
    else if (a == "--config") config = value();
    else if (a == "--skill") skill_path = value();
    else if (a == "--target") target = numbers(value(), ',');
    else if (a == "--duration") duration = std::atof(value().c_str());
    else if (a == "--realtime") realtime = value();
    else if (a == "--recover") recover = true;
    else if (a == "--tcp") tcp = true;
    else if (a == "--lcm-url") lcm_url = value();
    else if (a == "--lcm-targets") lcm_targets = value();
    else if (a == "--lcm-prefix") lcm_prefix = value();
    else return usage(("unknown argument " + a).c_str());
  }
  if (ip.empty()) return usage("--robot IP is required");
  if (!(duration > 0 && duration < 3600)) return usage("--duration must be in (0, 3600) s");
  if (mode != "hold" && mode != "impedance" && mode != "skill" && mode != "lcm") return usage("--mode must be hold, impedance, skill or lcm");
  if (mode == "impedance" && target.size() != 3 && target.size() != 4) return usage("--mode impedance needs --target dx,dy,dz[,deg_z]");
  if (mode == "skill" && skill_path.empty()) return usage("--mode skill needs --skill FILE");
  if (realtime != "enforce" && realtime != "ignore") return usage("--realtime must be enforce or ignore");

  tsk_model* model = nullptr;
  if ((arm == "fr3" ? tsk_model_new_fr3(&model) : arm == "panda" ? tsk_model_new_panda(&model) : TSK_ERR_INVALID_PARAMETER) != TSK_OK)
    return usage("--arm must be fr3 or panda");
  tsk_controller_config cfg;
  tsk_controller_config_default(model, &cfg);
  if (!config.empty() && !apply_config(config, &cfg)) return 2;
  tsk_skill* skill = nullptr;
  if (!skill_path.empty() && tsk_skill_load(skill_path.c_str(), &skill) != TSK_OK) {
    char msg[512];
    tsk_last_error_message(msg, sizeof msg, nullptr);
    std::fprintf(stderr, "teleskill-franka: %s\n", msg);
    return 2;
  }
  try {
    franka::Robot robot(ip, realtime == "enforce" ? franka::RealtimeConfig::kEnforce : franka::RealtimeConfig::kIgnore);
    teleskill::franka_adapter::CollisionThresholds c;
    robot.setCollisionBehavior(c.torque_lower, c.torque_upper, c.force_lower, c.force_upper);
    franka::RobotState s0 = robot.readOnce();
    tsk_robot_options opt;
    tsk_robot_options_default(&opt);
    if (tcp) {
      opt.use_F_T_EE = 1;
      for (int i = 0; i < 16; ++i) opt.F_T_EE[i] = s0.F_T_EE[i];
    }
    tsk_robot* core = nullptr;
    if (tsk_robot_new(model, &cfg, &opt, &core) != TSK_OK) {
      char msg[512];
      tsk_last_error_message(msg, sizeof msg, nullptr);
      std::fprintf(stderr, "teleskill-franka: %s\n", msg);
      return 2;
    }
    if (skill) tsk_robot_load_skill(core, skill);
    const char* url = lcm_url.empty() ? nullptr : lcm_url.c_str();
    auto lcm_fail = [&](const char* what) {
      char msg[512];
      tsk_last_error_message(msg, sizeof msg, nullptr);
      std::fprintf(stderr, "teleskill-franka: %s: %s\n", what, msg);
      tsk_robot_free(core);
      return 2;
    };
    // LCM targets: a receiving thread (not real-time) keeps the newest valid one in `slot`
    TargetSlot slot;
    std::atomic<bool> receiving{mode == "lcm"};
    tsk_lcm_target_subscriber* sub = nullptr;
    if (mode == "lcm" && tsk_lcm_target_subscriber_new(url, lcm_targets.c_str(), &sub) != TSK_OK) return lcm_fail("LCM target subscriber");
    std::thread receiver;
    if (sub) {
      receiver = std::thread([&] {
        tsk_lcm_target t;
        double age = 0.0;
        uint64_t rejected = 0, last = 0;
        while (receiving.load(std::memory_order_relaxed)) {
          const tsk_status st = tsk_lcm_target_subscriber_poll(sub, 50, &t, &age, &rejected);
          if (st == TSK_OK && t.utime != static_cast<int64_t>(last)) {
            last = static_cast<uint64_t>(t.utime);
            slot.store(t);
          }
        }
      });
    }
    // stops and joins the receiving thread on every way out of this block (also an exception)
    struct Joiner {
      std::atomic<bool>& flag;
      std::thread& thread;
      ~Joiner() {
        flag = false;
        if (thread.joinable()) thread.join();
      }
    } joiner{receiving, receiver};
    // per-cycle LCM messages
    tsk_lcm_robot_publisher* pub = nullptr;
    if (!lcm_prefix.empty() && tsk_lcm_robot_publisher_new(url, lcm_prefix.c_str(), 4096, 1e-3, &pub) != TSK_OK) {
      receiving = false;
      if (receiver.joinable()) receiver.join();
      tsk_lcm_target_subscriber_free(sub);
      return lcm_fail("LCM publisher");
    }
    uint64_t seen = 0;
    // mode command on the first cycle, from the pose the core latched at start
    bool sent = false;
    double goal_p[3], goal_q[4];
    auto hook = [&](tsk_robot* r, const tsk_robot_state& st, double) {
      if (mode == "lcm") {
        // a new LCM target: the follower takes it, stamped with its arrival on the robot clock
        double p[3], q[4];
        if (slot.load(seen, p, q)) tsk_robot_set_follow_target(r, p, q, st.time);
        return;
      }
      if (sent) return;
      sent = true;
      if (mode == "hold") return;
      double pose[16];
      // the start pose: the model's forward kinematics at the first state (allocation-free)
      tsk_robot_controlled_pose(r, st.q, pose);
      if (mode == "skill") {
        tsk_robot_set_skill(r, nullptr, nullptr);
        return;
      }
      const double half = (target.size() == 4 ? target[3] : 0.0) * M_PI / 360.0;
      double q0[4];
      quat_from_column_major(pose, q0);
      const double rz[4] = {std::cos(half), 0, 0, std::sin(half)};
      goal_q[0] = rz[0] * q0[0] - rz[3] * q0[3];
      goal_q[1] = rz[0] * q0[1] - rz[3] * q0[2];
      goal_q[2] = rz[0] * q0[2] + rz[3] * q0[1];
      goal_q[3] = rz[0] * q0[3] + rz[3] * q0[0];
      for (int i = 0; i < 3; ++i) goal_p[i] = pose[12 + i] + target[i];
      tsk_robot_set_impedance_target(r, goal_p, goal_q);
    };
    teleskill::franka_adapter::AfterStep after;
    if (pub) after = [&](const tsk_robot_state& st, const tsk_robot_output& out) { tsk_lcm_robot_publisher_push(pub, 0, &st, &out); };
    auto result = teleskill::franka_adapter::run_session(robot, core, duration, hook, recover, after);
    receiving = false;
    if (receiver.joinable()) receiver.join();
    tsk_lcm_target_subscriber_free(sub);
    if (pub) {
      tsk_lcm_stats ls{};
      tsk_lcm_robot_publisher_flush(pub, 2000);
      tsk_lcm_robot_publisher_stats(pub, &ls);
      std::printf("teleskill-franka: LCM published %llu messages, dropped %llu\n", static_cast<unsigned long long>(ls.published),
                  static_cast<unsigned long long>(ls.dropped));
      tsk_lcm_robot_publisher_free(pub);
    }
    std::printf("teleskill-franka: session %s after %ld cycles, phase %d, max |dtau| %.3f N·m, position %.5f %.5f %.5f, "
                "reference %.5f %.5f %.5f%s%s\n", result.completed ? "completed" : "ended by a robot error", result.cycles, result.phase,
                result.max_torque_step, result.final_position[0], result.final_position[1], result.final_position[2],
                result.final_reference[0], result.final_reference[1], result.final_reference[2], result.message.empty() ? "" : ", ",
                result.message.c_str());
    tsk_robot_free(core);
    tsk_skill_free(skill);
    tsk_model_free(model);
    return result.completed ? 0 : 1;
  } catch (const franka::Exception& e) {
    std::fprintf(stderr, "teleskill-franka: %s\n", e.what());
    tsk_skill_free(skill);
    tsk_model_free(model);
    return 1;
  }
}
