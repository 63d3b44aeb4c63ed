// Consumer of the installed package: C++ wrapper, fixed-size Panda path.
#include <teleskill/teleskill.hpp>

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
  std::printf("consumer ok: |N^T J^T| = %.1e\n", err);
  return err < 1e-9 ? 0 : 4;
}
