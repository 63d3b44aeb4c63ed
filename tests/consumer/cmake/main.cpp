// Consumer of the installed package: C++ wrapper, fixed-size Panda path, and the installed lcm-gen
// C++ types decoding what the library's LCM publisher wrote.
#include <teleskill/robot_state_t.hpp>
#include <teleskill/teleskill.hpp>
#include <unistd.h>

#include <string>

#include <cmath>
#include <cstdio>
#include <cstring>

int main() {
  if (std::strcmp(tsk_version(), TELESKILL_VERSION_STRING) != 0) return 1;
  auto model = teleskill::Model::panda_or_throw();
  auto dyn = teleskill::Dynamics<7>::create_or_throw(model);
  Eigen::Matrix<double, 7, 1> q = Eigen::Matrix<double, 7, 1>::Zero(), dq = q;
  q[3] = -1.5;
  if (dyn.pipeline(model, q, dq) != TSK_OK) return 2;
  Eigen::Matrix<double, 7, 7> nt;
  Eigen::Matrix<double, 6, 7> j;
  if (dyn.nullspace_t(nt) != TSK_OK || dyn.jacobian_base(j) != TSK_OK) return 3;
  const double err = (nt * j.transpose()).cwiseAbs().maxCoeff();  // Nᵀ Jᵀ = 0
  if (!(err < 1e-9)) return 4;

  // one controller step through the LCM publisher into a log; lcm-gen's robot_state_t decodes it
  const std::string log = "/tmp/tsk_consumer_" + std::to_string(getpid()) + ".lcmlog";
  {
    auto pub = teleskill::LcmPublisher::create_or_throw("file://" + log + "?mode=w", "CONSUMER_", 8);
    tsk_control_input in{};
    tsk_control_output out{};
    for (int i = 0; i < 7; ++i) in.q[i] = q[i], out.tau[i] = 0.5 * i;
    out.orientation[0] = 1.0;
    if (pub.push_control(99, in, out) != TSK_OK) return 5;
    pub.flush_or_throw();
  }
  auto reader = teleskill::LcmLog::open_read_or_throw(log);
  teleskill::LcmEvent e;
  teleskill::robot_state_t rs;
  bool found = false;
  while (reader.read_next(e) == TSK_OK)
    if (e.channel == "CONSUMER_ROBOT_STATE") found = teleskill::LcmLog::read_message(e, rs) == TSK_OK;
  unlink(log.c_str());
  if (!found || rs.utime != 99 || rs.q[3] != -1.5 || rs.tau_j_d[6] != 3.0) return 6;
  std::printf("consumer ok: |N^T J^T| = %.1e, lcm-gen robot_state_t q[3] = %.2f\n", err, rs.q[3]);
  return 0;
}
