// 01_dynamics (C++): the built-in Panda's gravity torque, task-space inertia and null-space
// projector at the ready pose, through the RAII/Eigen wrapper — same scenario as 01_dynamics.c.
#include <teleskill/teleskill.hpp>

#include <cmath>
#include <iostream>

int main() {
  try {
    auto model = teleskill::Model::panda_or_throw();
    auto dyn = teleskill::Dynamics<7>::create_or_throw(model);  // fixed-size 7-DoF path
    Eigen::Matrix<double, 7, 1> q, dq = Eigen::Matrix<double, 7, 1>::Zero();
    q << 0.0, -M_PI / 4, 0.0, -3 * M_PI / 4, 0.0, M_PI / 2, M_PI / 4;
    dyn.pipeline_or_throw(model, q, dq);  // set-up style; a 1 kHz loop would check the status
    Eigen::Matrix<double, 7, 1> g;
    Eigen::Matrix<double, 6, 6> lambda;
    Eigen::Matrix4d t;
    teleskill::check(dyn.gravity(g));
    teleskill::check(dyn.task_inertia(lambda));
    teleskill::check(dyn.tip_pose(t));
    std::cout << "teleskill " << tsk_version() << "\nflange position: " << t.block<3, 1>(0, 3).transpose()
              << "\ng(q): " << g.transpose() << "\nLambda diagonal: " << lambda.diagonal().transpose() << "\n";
  } catch (const teleskill::Error& e) {
    std::cerr << "teleskill: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
