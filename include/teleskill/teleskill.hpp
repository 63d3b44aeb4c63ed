// teleskill C++17 wrapper over the C ABI (teleskill.h): RAII handles and Eigen types.
//
// Every call returns tsk_status; the *_or_throw variants throw teleskill::Error and are meant
// for set-up code only — the 1 kHz path uses the status-returning calls, which neither
// allocate nor throw when given fixed-size Eigen objects.
#ifndef TELESKILL_HPP
#define TELESKILL_HPP

#include <teleskill/teleskill.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <iterator>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace teleskill {

/// Exception carrying a tsk_status and the library's message (set-up code only).
class Error : public std::runtime_error {
 public:
  Error(tsk_status status, const std::string& what) : std::runtime_error(what), status_(status) {}
  tsk_status status() const noexcept { return status_; }

 private:
  tsk_status status_;
};

/// The detail of the last failed call on this thread (model loading, payloads).
inline std::string last_error_message() {
  char buf[1024];
  size_t n = 0;
  if (tsk_last_error_message(buf, sizeof buf, &n) != TSK_OK) return {};
  return std::string(buf);
}

/// Throws Error unless `s` is TSK_OK.
inline void check(tsk_status s) {
  if (s != TSK_OK) {
    std::string msg = tsk_status_str(static_cast<int32_t>(s));
    const std::string detail = last_error_message();
    if (!detail.empty()) msg += ": " + detail;
    throw Error(s, msg);
  }
}

/// A robot model (owning). Movable, not copyable. Reading is thread-safe; payload setters
/// need exclusive access between control cycles.
class Model {
 public:
  Model() = default;
  explicit Model(tsk_model* h) noexcept : h_(h) {}
  Model(Model&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
  Model& operator=(Model&& o) noexcept {
    if (this != &o) {
      tsk_model_free(h_);
      h_ = std::exchange(o.h_, nullptr);
    }
    return *this;
  }
  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;
  ~Model() { tsk_model_free(h_); }

  /// The built-in Panda (flange panda_link8, Franka Hand, fingers closed).
  static tsk_status panda(Model& out) noexcept {
    tsk_model* h = nullptr;
    tsk_status s = tsk_model_new_panda(&h);
    if (s == TSK_OK) out = Model(h);
    return s;
  }
  static Model panda_or_throw() {
    Model m;
    check(panda(m));
    return m;
  }

  using Locks = std::vector<std::pair<std::string, double>>;

  /// Loads a URDF file reduced to the chain root→tip, with joints frozen at `locks`.
  static tsk_status from_urdf_file(const std::string& path, const std::string& tip, const Locks& locks, Model& out) {
    return load(tsk_model_new_from_urdf_file, path, tip, locks, out);
  }
  static Model from_urdf_file_or_throw(const std::string& path, const std::string& tip, const Locks& locks = {}) {
    Model m;
    check(from_urdf_file(path, tip, locks, m));
    return m;
  }
  /// As from_urdf_file, from URDF text in memory.
  static tsk_status from_urdf_string(const std::string& urdf, const std::string& tip, const Locks& locks, Model& out) {
    return load(tsk_model_new_from_urdf_string, urdf, tip, locks, out);
  }

  /// Number of generalised coordinates (0 for an empty handle).
  size_t nq() const noexcept {
    size_t n = 0;
    if (h_) tsk_model_nq(h_, &n);
    return n;
  }

  /// libfranka-style load payload: mass [kg], centre of mass in the tip frame [m], inertia about it [kg·m²].
  tsk_status set_load(double mass, const Eigen::Vector3d& com, const Eigen::Matrix3d& inertia) noexcept {
    return tsk_model_set_load(h_, mass, com.data(), inertia.data());
  }
  tsk_status set_end_effector(double mass, const Eigen::Vector3d& com, const Eigen::Matrix3d& inertia) noexcept {
    return tsk_model_set_end_effector(h_, mass, com.data(), inertia.data());
  }

  /// Index of the frame (URDF link) `name`, for Dynamics::frame_pose.
  tsk_status frame_index(const std::string& name, size_t& out) const noexcept { return tsk_model_frame_index(h_, name.c_str(), &out); }
  /// Position limits per coordinate [rad or m] (±infinity for continuous joints).
  tsk_status position_limits(Eigen::VectorXd& lower, Eigen::VectorXd& upper) const {
    lower.resize(static_cast<Eigen::Index>(nq()));
    upper.resize(static_cast<Eigen::Index>(nq()));
    return tsk_model_position_limits(h_, lower.data(), upper.data(), nq());
  }

  const tsk_model* get() const noexcept { return h_; }
  tsk_model* get() noexcept { return h_; }
  explicit operator bool() const noexcept { return h_ != nullptr; }

 private:
  using Loader = tsk_status (*)(const char*, const char*, const char* const*, const double*, size_t, tsk_model**);
  static tsk_status load(Loader loader, const std::string& source, const std::string& tip, const Locks& locks, Model& out) {
    std::vector<const char*> names;
    std::vector<double> values;
    for (const auto& l : locks) {
      names.push_back(l.first.c_str());
      values.push_back(l.second);
    }
    tsk_model* h = nullptr;
    tsk_status s = loader(source.c_str(), tip.c_str(), names.data(), values.data(), locks.size(), &h);
    if (s == TSK_OK) out = Model(h);
    return s;
  }

  tsk_model* h_ = nullptr;
};

/// Dynamics workspace for one model. N = 7 gives fixed-size Eigen outputs (Panda fast path);
/// Eigen::Dynamic works for any model. Not thread-safe: one per thread.
template <int N = Eigen::Dynamic>
class Dynamics {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Matrix = Eigen::Matrix<double, N, N>;
  using Jacobian = Eigen::Matrix<double, 6, N>;
  using JacobianInverse = Eigen::Matrix<double, N, 6>;
  using Matrix6 = Eigen::Matrix<double, 6, 6>;
  using Vector6 = Eigen::Matrix<double, 6, 1>;

  Dynamics() = default;
  Dynamics(Dynamics&& o) noexcept : h_(std::exchange(o.h_, nullptr)), nq_(o.nq_) {}
  Dynamics& operator=(Dynamics&& o) noexcept {
    if (this != &o) {
      tsk_dynamics_free(h_);
      h_ = std::exchange(o.h_, nullptr);
      nq_ = o.nq_;
    }
    return *this;
  }
  Dynamics(const Dynamics&) = delete;
  Dynamics& operator=(const Dynamics&) = delete;
  ~Dynamics() { tsk_dynamics_free(h_); }

  /// Creates a workspace for `model`; TSK_ERR_SIZE_MISMATCH when N is fixed and differs from nq.
  static tsk_status create(const Model& model, Dynamics& out) noexcept {
    const size_t nq = model.nq();
    if (N != Eigen::Dynamic && static_cast<size_t>(N) != nq) return TSK_ERR_SIZE_MISMATCH;
    tsk_dynamics* h = nullptr;
    tsk_status s = tsk_dynamics_new(model.get(), &h);
    if (s == TSK_OK) {
      out = Dynamics();
      out.h_ = h;
      out.nq_ = nq;
    }
    return s;
  }
  static Dynamics create_or_throw(const Model& model) {
    Dynamics d;
    check(create(model, d));
    return d;
  }

  /// Everything from (q, q̇): allocation-free. Read the results with the getters below.
  tsk_status pipeline(const Model& model, const Eigen::Ref<const Vector>& q, const Eigen::Ref<const Vector>& dq) noexcept {
    return tsk_dynamics_pipeline(h_, model.get(), q.data(), static_cast<size_t>(q.size()), dq.data(), static_cast<size_t>(dq.size()));
  }
  void pipeline_or_throw(const Model& model, const Eigen::Ref<const Vector>& q, const Eigen::Ref<const Vector>& dq) {
    check(pipeline(model, q, dq));
  }
  tsk_status inverse_dynamics(const Model& model, const Eigen::Ref<const Vector>& q, const Eigen::Ref<const Vector>& dq,
                              const Eigen::Ref<const Vector>& ddq, Vector& tau) noexcept {
    if (q.size() != dq.size() || q.size() != ddq.size()) return TSK_ERR_SIZE_MISMATCH;
    tsk_status s = tsk_dynamics_inverse_dynamics(h_, model.get(), q.data(), dq.data(), ddq.data(), static_cast<size_t>(q.size()));
    return s == TSK_OK ? fetch(TSK_TAU, tau) : s;
  }

  tsk_status mass_matrix(Matrix& out) const noexcept { return fetch(TSK_MASS_MATRIX, out); }
  tsk_status gravity(Vector& out) const noexcept { return fetch(TSK_GRAVITY_TORQUE, out); }
  tsk_status coriolis(Vector& out) const noexcept { return fetch(TSK_CORIOLIS_TORQUE, out); }
  /// Base-frame (libfranka zeroJacobian / Pinocchio LOCAL_WORLD_ALIGNED) tip Jacobian.
  tsk_status jacobian_base(Jacobian& out) const noexcept { return fetch(TSK_JACOBIAN_BASE, out); }
  /// Tip-frame (libfranka bodyJacobian / Pinocchio LOCAL) tip Jacobian.
  tsk_status jacobian_end_effector(Jacobian& out) const noexcept { return fetch(TSK_JACOBIAN_EE, out); }
  tsk_status jdot_qdot(Vector6& out) const noexcept { return fetch(TSK_JDOT_QDOT, out); }
  tsk_status task_inertia(Matrix6& out) const noexcept { return fetch(TSK_TASK_INERTIA, out); }
  tsk_status jbar(JacobianInverse& out) const noexcept { return fetch(TSK_JBAR, out); }
  tsk_status nullspace_t(Matrix& out) const noexcept { return fetch(TSK_NULLSPACE_T, out); }
  tsk_status task_coriolis(Vector6& out) const noexcept { return fetch(TSK_TASK_CORIOLIS, out); }
  tsk_status task_gravity(Vector6& out) const noexcept { return fetch(TSK_TASK_GRAVITY, out); }
  tsk_status tip_pose(Eigen::Matrix4d& out) const noexcept { return fetch(TSK_O_T_TIP, out); }
  tsk_status conditioning(tsk_task_conditioning& out) const noexcept { return tsk_dynamics_conditioning(h_, &out); }
  /// σ_min(J), manipulability and cond(J·M⁻¹·Jᵀ) of the last pipeline call.
  tsk_status singularity_metrics(tsk_singularity_metrics& out) const noexcept { return tsk_dynamics_singularity_metrics(h_, &out); }
  /// Forward kinematics only (every frame pose; read them with frame_pose / tip_pose).
  tsk_status forward_kinematics(const Model& model, const Eigen::Ref<const Vector>& q) noexcept {
    return tsk_dynamics_forward_kinematics(h_, model.get(), q.data(), static_cast<size_t>(q.size()));
  }
  /// Pose of frame `frame` (Model::frame_index) after the last FK or pipeline.
  tsk_status frame_pose(const Model& model, size_t frame, Eigen::Matrix4d& out) const noexcept {
    return tsk_dynamics_frame_pose(h_, model.get(), frame, static_cast<int32_t>(TSK_COLUMN_MAJOR), out.data(), 16);
  }

  size_t nq() const noexcept { return nq_; }
  tsk_dynamics* get() noexcept { return h_; }

 private:
  template <class M>
  tsk_status fetch(tsk_quantity q, M& out) const noexcept {
    size_t rows = 0, cols = 0;
    tsk_status s = tsk_dynamics_quantity_shape(h_, static_cast<int32_t>(q), &rows, &cols);
    if (s != TSK_OK) return s;
    if (M::RowsAtCompileTime == Eigen::Dynamic || M::ColsAtCompileTime == Eigen::Dynamic) {
      if (static_cast<size_t>(out.rows()) != rows || static_cast<size_t>(out.cols()) != cols) {
        out.resize(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));  // allocates only when sizes change
      }
    } else if (static_cast<size_t>(out.rows()) != rows || static_cast<size_t>(out.cols()) != cols) {
      return TSK_ERR_SIZE_MISMATCH;
    }
    static_assert(!M::IsRowMajor, "pass column-major Eigen matrices");
    return tsk_dynamics_get(h_, static_cast<int32_t>(q), static_cast<int32_t>(TSK_COLUMN_MAJOR), out.data(), rows * cols);
  }

  tsk_dynamics* h_ = nullptr;
  size_t nq_ = 0;
};


namespace detail {
/// Owning pointer for a C handle with its tsk_*_free function.
template <class T, void (*Free)(T*)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(T* h) noexcept : h_(h) {}
  Handle(Handle&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      Free(h_);
      h_ = std::exchange(o.h_, nullptr);
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { Free(h_); }
  T* get() const noexcept { return h_; }
  /// A slot for a C constructor's `T** out`: the new handle replaces (and frees) the current
  /// one only if the constructor wrote one, i.e. succeeded — a failed create leaves the
  /// object as it was. The slot is a temporary that commits at the end of the full expression.
  class Slot {
   public:
    explicit Slot(Handle& owner) noexcept : owner_(owner) {}
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;
    ~Slot() {
      if (fresh_ != nullptr) owner_ = Handle(fresh_);
    }
    operator T**() noexcept { return &fresh_; }

   private:
    Handle& owner_;
    T* fresh_ = nullptr;
  };
  Slot out() noexcept { return Slot(*this); }
  explicit operator bool() const noexcept { return h_ != nullptr; }
  /// Forgets the handle without freeing it: the C side took ownership (e.g. a policy moved
  /// into its executor).
  void release_to_owner() noexcept { h_ = nullptr; }

 private:
  T* h_ = nullptr;
};
}  // namespace detail

/// 7-DoF Cartesian impedance / hybrid force-position controller with null-space posture and the
/// safety layer (Panda defaults or a full tsk_controller_config). `step` is allocation-free and
/// never throws; the output always holds finite torques within the torque and rate limits, with
/// the controller state in `status`. Not thread-safe: one thread steps it. It keeps its own copy
/// of the model: payload changes go through set_load.
class Controller {
 public:
  static tsk_status create(const Model& model, Controller& out) noexcept {
    return tsk_controller_new_panda(model.get(), out.h_.out());
  }
  static Controller create_or_throw(const Model& model) {
    Controller c;
    check(create(model, c));
    return c;
  }
  /// With a full configuration (see default_controller_config).
  static tsk_status create(const Model& model, const tsk_controller_config& config, Controller& out) noexcept {
    return tsk_controller_new(model.get(), &config, out.h_.out());
  }
  static Controller create_or_throw(const Model& model, const tsk_controller_config& config) {
    Controller c;
    check(create(model, config, c));
    return c;
  }
  tsk_status config(tsk_controller_config& out) const noexcept { return tsk_controller_config_get(h_.get(), &out); }
  tsk_status set_stiffness(const Eigen::Matrix<double, 6, 1>& k) noexcept { return tsk_controller_set_stiffness(h_.get(), k.data(), 6); }
  tsk_status set_damping_ratio(const Eigen::Matrix<double, 6, 1>& z) noexcept { return tsk_controller_set_damping_ratio(h_.get(), z.data(), 6); }
  /// The torque the robot applies now (e.g. libfranka's tau_J_d at start): the first command is rate-limited from it.
  tsk_status set_last_sent(const Eigen::Matrix<double, 7, 1>& tau) noexcept { return tsk_controller_set_last_sent(h_.get(), tau.data(), 7); }
  tsk_status counters(tsk_controller_counters& out) const noexcept { return tsk_controller_counters_get(h_.get(), &out); }
  /// libfranka-style load (m_load, F_x_Cload, I_load about the centre of mass).
  tsk_status set_load(double mass, const Eigen::Vector3d& com, const Eigen::Matrix3d& inertia) noexcept {
    return tsk_controller_set_load(h_.get(), mass, com.data(), inertia.data());
  }
  tsk_status reset() noexcept { return tsk_controller_reset(h_.get()); }
  tsk_status step(const tsk_control_input& in, tsk_control_output& out) noexcept { return tsk_controller_step(h_.get(), &in, &out); }
  tsk_controller* get() const noexcept { return h_.get(); }

 private:
  detail::Handle<tsk_controller, tsk_controller_free> h_;
};

/// The built-in 1 kHz simulator of a 7-DoF model (the robot adds gravity, like the Franka firmware).
class Simulator {
 public:
  using Vector7 = Eigen::Matrix<double, 7, 1>;
  /// `plane_z`: height of a horizontal contact plane [m], NaN for none.
  static tsk_status create(const Model& model, const Vector7& q0, double plane_z, Simulator& out) noexcept {
    return tsk_simulator_new(model.get(), q0.data(), 7, plane_z, out.h_.out());
  }
  static tsk_status create(const Model& model, const tsk_simulator_config& config, const Vector7& q0, Simulator& out) noexcept {
    return tsk_simulator_new_with_config(model.get(), &config, q0.data(), 7, out.h_.out());
  }
  static Simulator create_or_throw(const Model& model, const tsk_simulator_config& config, const Vector7& q0) {
    Simulator s;
    check(create(model, config, q0, s));
    return s;
  }
  tsk_status set_external_wrench(const Eigen::Matrix<double, 6, 1>& w) noexcept { return tsk_simulator_set_external_wrench(h_.get(), w.data(), 6); }
  /// The simulated arm's load (same convention as Controller::set_load).
  tsk_status set_load(double mass, const Eigen::Vector3d& com, const Eigen::Matrix3d& inertia) noexcept {
    return tsk_simulator_set_load(h_.get(), mass, com.data(), inertia.data());
  }
  /// Tip pose as a 4×4 homogeneous transform (Eigen is column-major, like the C layout).
  tsk_status tip_pose(Eigen::Matrix4d& o_t_tip) const noexcept { return tsk_simulator_tip_pose(h_.get(), o_t_tip.data(), 16); }
  static Simulator create_or_throw(const Model& model, const Vector7& q0, double plane_z = std::nan("")) {
    Simulator s;
    check(create(model, q0, plane_z, s));
    return s;
  }
  tsk_status step(const Vector7& tau) noexcept { return tsk_simulator_step(h_.get(), tau.data(), 7); }
  /// Fills the controller input's state fields (q, dq, time, measured wrench).
  tsk_status state(tsk_control_input& in) const noexcept {
    return tsk_simulator_state(h_.get(), in.q, in.dq, &in.time, in.wrench_ext);
  }
  tsk_simulator* get() const noexcept { return h_.get(); }

 private:
  detail::Handle<tsk_simulator, tsk_simulator_free> h_;
};

/// A learned skill (JSON file or fitted from samples) and its composite Cartesian DMP rollout.
/// Movable, not copyable; every handle has its own identity (a rollout works only with the
/// Skill it was made from: another one, even a copy, gives TSK_ERR_WRONG_MODEL).
class Skill {
 public:
  Skill() = default;
  /// Takes ownership of a skill made by the C ABI (tsk_library_get, tsk_correction_fold, …).
  explicit Skill(tsk_skill* h) noexcept : h_(h) {}
  static tsk_status load(const std::string& path, Skill& out) { return tsk_skill_load(path.c_str(), out.h_.out()); }
  static Skill load_or_throw(const std::string& path) {
    Skill s;
    check(load(path, s));
    return s;
  }
  tsk_status save(const std::string& path) const { return tsk_skill_save(h_.get(), path.c_str()); }
  const tsk_skill* get() const noexcept { return h_.get(); }

 private:
  detail::Handle<tsk_skill, tsk_skill_free> h_;
};

/// One rollout of a skill; poses are (x, y, z, qw, qx, qy, qz), twists linear then angular.
class Dmp {
 public:
  using Pose = Eigen::Matrix<double, 7, 1>;
  static tsk_status create(const Skill& skill, double dt, double duration, const Pose& start, const Pose& goal, Dmp& out) noexcept {
    return tsk_dmp_new(skill.get(), dt, duration, start.data(), goal.data(), out.h_.out());
  }
  /// One step; `status` TSK_DMP_RUNNING, TSK_DMP_FINISHED (past the demonstrated duration) or
  /// TSK_DMP_NON_FINITE (non-finite input). `goal` and `pose` may be the same object.
  tsk_status step(const Skill& skill, const Pose& goal, Pose& pose, Eigen::Matrix<double, 6, 1>& twist, int32_t& status) noexcept {
    return tsk_dmp_step(h_.get(), skill.get(), goal.data(), nullptr, pose.data(), twist.data(), &status);
  }

 private:
  detail::Handle<tsk_dmp, tsk_dmp_free> h_;
};

/// Kalman filter for a 6-axis force/torque signal.
class FtFilter {
 public:
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  static tsk_status create(double dt, const Vector6& q, const Vector6& r, double p0, double gate, FtFilter& out) noexcept {
    return tsk_ft_filter_new(dt, q.data(), r.data(), p0, gate, out.h_.out());
  }
  /// `sample_status`: 0 fused, 1 non-finite (state kept), 2 gated outlier.
  tsk_status step(const Vector6& z, Vector6& estimate, int32_t& sample_status) noexcept {
    return tsk_ft_filter_step(h_.get(), z.data(), estimate.data(), &sample_status);
  }

 private:
  detail::Handle<tsk_ft_filter, tsk_ft_filter_free> h_;
};

// ---- skills: sequencing, behaviour tree, correction, force DMP, library ----

/// The default learning, rollout and correction settings (fill, then change what you need).
inline tsk_learn_config learn_config_default() noexcept {
  tsk_learn_config c{};
  tsk_learn_config_default(&c);
  return c;
}
inline tsk_dmp_config dmp_config_default() noexcept {
  tsk_dmp_config c{};
  tsk_dmp_config_default(&c);
  return c;
}
inline tsk_correction_config correction_config_default() noexcept {
  tsk_correction_config c{};
  tsk_correction_config_default(&c);
  return c;
}

/// A demonstration: rows t, x, y, z (4 columns) or t, x, y, z, qw, qx, qy, qz (8 columns).
using DemoMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Learns a skill named `name` from `demo` with `config` (see learn_config_default).
inline tsk_status fit_skill(const DemoMatrix& demo, const tsk_learn_config& config, const std::string& name, Skill& out) {
  tsk_skill* h = nullptr;
  const tsk_status s = tsk_skill_fit_with_config(demo.data(), static_cast<size_t>(demo.rows()), static_cast<size_t>(demo.cols()), &config,
                                                 name.c_str(), &h);
  if (s == TSK_OK) out = Skill(h);
  return s;
}
inline Skill fit_skill_or_throw(const DemoMatrix& demo, const tsk_learn_config& config = learn_config_default(), const std::string& name = "skill") {
  Skill s;
  check(fit_skill(demo, config, name, s));
  return s;
}

/// What a skill learned (basis count, duration, demo start/goal, junction velocity).
inline tsk_status skill_info(const Skill& skill, tsk_skill_info& out) noexcept { return tsk_skill_get_info(skill.get(), &out); }
inline tsk_skill_info skill_info_or_throw(const Skill& skill) {
  tsk_skill_info i{};
  check(skill_info(skill, i));
  return i;
}
/// The skill's name (set-up code: allocates).
inline std::string skill_name(const Skill& skill) {
  size_t n = 0;
  if (tsk_skill_name(skill.get(), nullptr, 0, &n) != TSK_OK) return {};  // length query
  std::string s(n + 1, '\0');
  if (tsk_skill_name(skill.get(), &s[0], s.size(), &n) != TSK_OK) return {};
  s.resize(n);
  return s;
}

/// A composite Cartesian DMP rollout with every control: phase stopping, temporal coupling,
/// moving goal, coupling term (tsk_dmp_input), reset to a new start/goal with a start velocity,
/// online duration change. Poses are (x, y, z, qw, qx, qy, qz). The step calls never allocate or
/// throw; pass the Skill the rollout was made from (another one gives TSK_ERR_WRONG_MODEL).
class DmpRollout {
 public:
  using Pose = Eigen::Matrix<double, 7, 1>;
  using Vector3 = Eigen::Matrix<double, 3, 1>;
  static tsk_status create(const Skill& skill, const tsk_dmp_config& config, const Pose& start, const Pose& goal, DmpRollout& out) noexcept {
    return tsk_dmp_new_with_config(skill.get(), &config, start.data(), goal.data(), out.h_.out());
  }
  static DmpRollout create_or_throw(const Skill& skill, const tsk_dmp_config& config, const Pose& start, const Pose& goal) {
    DmpRollout d;
    check(create(skill, config, start, goal, d));
    return d;
  }
  /// Restarts at `start` moving at `velocity` [m/s] and `angular_velocity` [rad/s], aimed at `goal`.
  tsk_status reset(const Skill& skill, const Pose& start, const Pose& goal, const Vector3& velocity = Vector3::Zero(),
                   const Vector3& angular_velocity = Vector3::Zero()) noexcept {
    return tsk_dmp_reset(h_.get(), skill.get(), start.data(), velocity.data(), angular_velocity.data(), goal.data());
  }
  /// One step; `status` TSK_DMP_RUNNING, TSK_DMP_FINISHED (past the demonstrated duration) or
  /// TSK_DMP_NON_FINITE (non-finite input; `output` not written).
  tsk_status step(const Skill& skill, const tsk_dmp_input& input, tsk_dmp_output& output, int32_t& status) noexcept {
    return tsk_dmp_step_input(h_.get(), skill.get(), &input, &output, &status);
  }
  /// One step towards a goal whose orientation turns at `goal_angular_velocity` [rad/s, base
  /// frame] (full-pose moving goal, tsk_dmp_step_full_pose).
  tsk_status step(const Skill& skill, const tsk_dmp_input& input, const Vector3& goal_angular_velocity, tsk_dmp_output& output,
                  int32_t& status) noexcept {
    return tsk_dmp_step_full_pose(h_.get(), skill.get(), &input, goal_angular_velocity.data(), &output, &status);
  }
  /// A fixed-goal input (no tracking error, no coupling).
  static tsk_dmp_input fixed_input(const Pose& goal) noexcept {
    tsk_dmp_input in{};
    Eigen::Map<Pose>(in.goal) = goal;
    return in;
  }
  tsk_status set_duration(double duration) noexcept { return tsk_dmp_set_duration(h_.get(), duration); }
  tsk_status output(tsk_dmp_output& out) const noexcept { return tsk_dmp_get_output(h_.get(), &out); }
  const tsk_dmp* get() const noexcept { return h_.get(); }

 private:
  detail::Handle<tsk_dmp, tsk_dmp_free> h_;
};

/// Primitives one after the other with continuous pose and velocity at the junctions (thesis
/// eqs. 5.12–5.13). Owns copies of its skills; `step` never allocates or throws.
class Sequence {
 public:
  using Pose = Eigen::Matrix<double, 7, 1>;
  /// `items[k].skill` indexes `skills`.
  static tsk_status create(const std::vector<const Skill*>& skills, const std::vector<tsk_sequence_item>& items, const Pose& start,
                           const tsk_dmp_config& config, Sequence& out) {
    std::vector<const tsk_skill*> raw;
    raw.reserve(skills.size());
    for (const Skill* s : skills) raw.push_back(s ? s->get() : nullptr);
    return tsk_sequence_new(raw.data(), raw.size(), items.data(), items.size(), start.data(), &config, out.h_.out());
  }
  static Sequence create_or_throw(const std::vector<const Skill*>& skills, const std::vector<tsk_sequence_item>& items, const Pose& start,
                                  const tsk_dmp_config& config = dmp_config_default()) {
    Sequence s;
    check(create(skills, items, start, config, s));
    return s;
  }
  /// An item running skill `skill` (index) towards `goal`.
  static tsk_sequence_item item(size_t skill, const Pose& goal) noexcept {
    tsk_sequence_item it{};
    it.skill = skill;
    Eigen::Map<Pose>(it.goal) = goal;
    return it;
  }
  /// `status` TSK_SEQUENCE_RUNNING, TSK_SEQUENCE_FINISHED (the last item reached its end) or
  /// TSK_SEQUENCE_NON_FINITE; `current` the running item.
  tsk_status step(tsk_dmp_output& output, int32_t& status, size_t& current) noexcept {
    return tsk_sequence_step(h_.get(), &output, &status, &current);
  }
  size_t current() const noexcept {
    size_t c = 0;
    tsk_sequence_current(h_.get(), &c);
    return c;
  }
  /// Set-up call (rebuilds the rollout states).
  tsk_status restart(const Pose& start) noexcept { return tsk_sequence_restart(h_.get(), start.data()); }

 private:
  detail::Handle<tsk_sequence, tsk_sequence_free> h_;
};

/// A behaviour tree over a flat node description (see tsk_bt_new); ticked with any callable
/// `leaf(uint16_t id, tsk_bt_node_kind kind)` returning a tsk_bt_status (or its int32_t value),
/// or a `bool` (true → TSK_BT_SUCCESS, false → TSK_BT_FAILURE, as in the Python binding).
/// An exception thrown by the callable never crosses the C ABI (that would be undefined
/// behaviour): it makes the tick return TSK_ERR_BT_LEAF (and resets the tree) instead.
class BehaviorTree {
 public:
  static tsk_bt_node leaf(tsk_bt_node_kind kind, uint16_t id) noexcept {
    tsk_bt_node n{};
    n.kind = kind;
    n.leaf_id = id;
    return n;
  }
  static tsk_bt_node composite(tsk_bt_node_kind kind, size_t first_child, size_t n_children) noexcept {
    tsk_bt_node n{};
    n.kind = kind;
    n.first_child = first_child;
    n.n_children = n_children;
    return n;
  }
  static tsk_status create(const std::vector<tsk_bt_node>& nodes, const std::vector<size_t>& children, size_t root, BehaviorTree& out) noexcept {
    return tsk_bt_new(nodes.data(), nodes.size(), children.data(), children.size(), root, out.h_.out());
  }
  static BehaviorTree create_or_throw(const std::vector<tsk_bt_node>& nodes, const std::vector<size_t>& children, size_t root = 0) {
    BehaviorTree t;
    check(create(nodes, children, root, t));
    return t;
  }
  /// One tick; `leaf` is called for every leaf reached (it must not tick this tree).
  template <class Leaf>
  tsk_status tick(Leaf& leaf, tsk_bt_status& result) noexcept {
    return tsk_bt_tick(h_.get(), &BehaviorTree::trampoline<Leaf>, &leaf, &result);
  }
  tsk_status reset() noexcept { return tsk_bt_reset(h_.get()); }

 private:
  template <class Leaf>
  static int32_t trampoline(void* user, uint16_t id, tsk_bt_node_kind kind) noexcept {
    using R = std::decay_t<decltype((*static_cast<Leaf*>(user))(id, kind))>;
    static_assert(std::is_same_v<R, tsk_bt_status> || std::is_integral_v<R>, "a behaviour-tree leaf returns tsk_bt_status, int32_t or bool");
    try {
      if constexpr (std::is_same_v<R, bool>) {
        return (*static_cast<Leaf*>(user))(id, kind) ? TSK_BT_SUCCESS : TSK_BT_FAILURE;
      } else {
        return static_cast<int32_t>((*static_cast<Leaf*>(user))(id, kind));
      }
    } catch (...) {
      return -1;  // not a tsk_bt_status: the tick reports TSK_ERR_BT_LEAF
    }
  }
  detail::Handle<tsk_bt, tsk_bt_free> h_;
};

/// Human correction of one skill (thesis eqs. 5.10–5.11, 5.21–5.22): correction dynamics driven
/// by the operator's input, the interaction term H learned online, folded into a new skill.
/// `input`, `update` and `eval` never allocate or throw.
class Correction {
 public:
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  static tsk_status create(const Skill& skill, const tsk_correction_config& config, Correction& out) noexcept {
    return tsk_correction_new(skill.get(), &config, out.h_.out());
  }
  static Correction create_or_throw(const Skill& skill, const tsk_correction_config& config = correction_config_default()) {
    Correction c;
    check(create(skill, config, c));
    return c;
  }
  tsk_status set_mode(tsk_correction_mode mode) noexcept { return tsk_correction_set_mode(h_.get(), static_cast<int32_t>(mode)); }
  tsk_correction_mode mode() const noexcept {
    tsk_correction_mode m = TSK_CORRECTION_AUTONOMOUS;
    tsk_correction_get_mode(h_.get(), &m);
    return m;
  }
  /// One step of δÿ + b_c δẏ + k_c δy = u over `dt`; `state` receives δy, δẏ, δÿ.
  tsk_status input(const Vector6& u, double dt, tsk_correction_state& state) noexcept { return tsk_correction_input(h_.get(), u.data(), dt, &state); }
  /// Learns from a correction sample seen at `phase` of a rollout at temporal scale `tau`.
  tsk_status update(double phase, double tau, const tsk_correction_state& sample) noexcept {
    return tsk_correction_update(h_.get(), phase, tau, &sample);
  }
  /// H(phase), to pass as tsk_dmp_input::coupling.
  tsk_status eval(double phase, Vector6& h) const noexcept { return tsk_correction_eval(h_.get(), phase, h.data()); }
  /// The corrected skill; `recorded_on` is the rollout the corrections were made on (nullptr:
  /// recorded at the demonstrated start and goal).
  tsk_status fold(const DmpRollout* recorded_on, const std::string& name, Skill& out) const {
    tsk_skill* h = nullptr;
    const tsk_status s = tsk_correction_fold(h_.get(), recorded_on ? recorded_on->get() : nullptr, name.c_str(), &h);
    if (s == TSK_OK) out = Skill(h);
    return s;
  }
  Skill fold_or_throw(const DmpRollout* recorded_on, const std::string& name) const {
    Skill s;
    check(fold(recorded_on, name, s));
    return s;
  }

 private:
  detail::Handle<tsk_correction, tsk_correction_free> h_;
};

/// A learned force/wrench profile of D components (1…6) and its rollout (the desired wrench of
/// the hybrid force/position controller). The skill lives in memory only (no file format).
template <int D>
class ForceSkill {
  static_assert(D >= 1 && D <= 6, "a force profile has 1…6 components");

 public:
  /// Rows of D samples, uniformly spaced in time.
  using Samples = Eigen::Matrix<double, Eigen::Dynamic, D, D == 1 ? Eigen::ColMajor : Eigen::RowMajor>;
  static tsk_status fit(const Samples& samples, double dt, size_t n_basis, tsk_scaling scaling, ForceSkill& out) noexcept {
    return tsk_force_skill_fit(samples.data(), static_cast<size_t>(samples.rows()), D, dt, n_basis, static_cast<int32_t>(scaling), out.h_.out());
  }
  static ForceSkill fit_or_throw(const Samples& samples, double dt, size_t n_basis = 0, tsk_scaling scaling = TSK_SCALING_IDENTITY) {
    ForceSkill s;
    check(fit(samples, dt, n_basis, scaling, s));
    return s;
  }
  tsk_status info(tsk_force_skill_info& out) const noexcept { return tsk_force_skill_get_info(h_.get(), &out); }
  const tsk_force_skill* get() const noexcept { return h_.get(); }

 private:
  detail::Handle<tsk_force_skill, tsk_force_skill_free> h_;
};

template <int D>
class ForceDmp {
 public:
  using Vector = Eigen::Matrix<double, D, 1>;
  /// `duration` ≤ 0: the demonstration's.
  static tsk_status create(const ForceSkill<D>& skill, double dt, double duration, ForceDmp& out) noexcept {
    return tsk_force_dmp_new(skill.get(), dt, duration, out.h_.out());
  }
  static ForceDmp create_or_throw(const ForceSkill<D>& skill, double dt, double duration = 0.0) {
    ForceDmp d;
    check(create(skill, dt, duration, d));
    return d;
  }
  tsk_status reset(const Vector& start, const Vector& goal) noexcept { return tsk_force_dmp_reset(h_.get(), start.data(), goal.data(), D); }
  /// One period: the desired components and the canonical time s.
  tsk_status step(Vector& wrench, double& canonical_time) noexcept { return tsk_force_dmp_step(h_.get(), wrench.data(), D, &canonical_time); }

 private:
  detail::Handle<tsk_force_dmp, tsk_force_dmp_free> h_;
};

/// Named skills in one versioned file. Set-up code (names and skills are copied out).
class SkillLibrary {
 public:
  static tsk_status create(SkillLibrary& out) noexcept { return tsk_library_new(out.h_.out()); }
  static SkillLibrary create_or_throw() {
    SkillLibrary l;
    check(create(l));
    return l;
  }
  static tsk_status load(const std::string& path, SkillLibrary& out) noexcept { return tsk_library_load(path.c_str(), out.h_.out()); }
  static SkillLibrary load_or_throw(const std::string& path) {
    SkillLibrary l;
    check(load(path, l));
    return l;
  }
  tsk_status save(const std::string& path) const noexcept { return tsk_library_save(h_.get(), path.c_str()); }
  size_t size() const noexcept {
    size_t n = 0;
    tsk_library_count(h_.get(), &n);
    return n;
  }
  /// Names in byte order.
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (size_t i = 0, n = size(); i < n; ++i) {
      size_t len = 0;
      if (tsk_library_name(h_.get(), i, nullptr, 0, &len) != TSK_OK) break;  // length query
      std::string s(len + 1, '\0');
      if (tsk_library_name(h_.get(), i, &s[0], s.size(), &len) != TSK_OK) break;
      s.resize(len);
      out.push_back(std::move(s));
    }
    return out;
  }
  /// A copy of the skill `name`; TSK_ERR_SKILL_NOT_FOUND when there is none.
  tsk_status get(const std::string& name, Skill& out) const {
    tsk_skill* h = nullptr;
    const tsk_status s = tsk_library_get(h_.get(), name.c_str(), &h);
    if (s == TSK_OK) out = Skill(h);
    return s;
  }
  Skill get_or_throw(const std::string& name) const {
    Skill s;
    check(get(name, s));
    return s;
  }
  /// Adds a copy under `name` (empty: the skill's own name), replacing one of that name.
  tsk_status insert(const Skill& skill, const std::string& name = "") noexcept {
    return tsk_library_insert(h_.get(), skill.get(), name.empty() ? nullptr : name.c_str());
  }
  tsk_status remove(const std::string& name) noexcept { return tsk_library_remove(h_.get(), name.c_str()); }

 private:
  detail::Handle<tsk_library, tsk_library_free> h_;
};

/// The layup coverage plan (thesis §7.5.4): strips as (start, goal) poses, junction waypoints,
/// the plane normal. Set-up code.
struct CoveragePlan {
  using Pose = Eigen::Matrix<double, 7, 1>;
  /// Lifted by the clearance above the previous goal, above the next start, the next start.
  struct Transition {
    Pose lift, above_next, next_start;
  };
  std::vector<std::pair<Pose, Pose>> strips;
  std::vector<Transition> transitions;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
};

/// Plans the strips over the part with corners `vertices` (rows P1…P4, x, y, z [m]).
inline tsk_status coverage_plan(const Eigen::Matrix<double, 4, 3, Eigen::RowMajor>& vertices, double roller_width, double clearance,
                                double planarity_tolerance, CoveragePlan& out) {
  size_t n = 0;
  tsk_status s = tsk_coverage_plan(vertices.data(), roller_width, clearance, planarity_tolerance, nullptr, 0, nullptr, 0, nullptr, &n);
  if (s != TSK_OK) return s;
  std::vector<double> strips(14 * n), transitions(21 * (n - 1));
  Eigen::Vector3d normal;
  s = tsk_coverage_plan(vertices.data(), roller_width, clearance, planarity_tolerance, strips.data(), strips.size(), transitions.data(),
                        transitions.size(), normal.data(), &n);
  if (s != TSK_OK) return s;
  out.strips.clear();
  out.transitions.clear();
  for (size_t k = 0; k < n; ++k)
    out.strips.emplace_back(Eigen::Map<const CoveragePlan::Pose>(&strips[14 * k]), Eigen::Map<const CoveragePlan::Pose>(&strips[14 * k + 7]));
  for (size_t k = 0; k + 1 < n; ++k)
    out.transitions.push_back({Eigen::Map<const CoveragePlan::Pose>(&transitions[21 * k]), Eigen::Map<const CoveragePlan::Pose>(&transitions[21 * k + 7]),
                               Eigen::Map<const CoveragePlan::Pose>(&transitions[21 * k + 14])});
  out.normal = normal;
  return TSK_OK;
}
inline CoveragePlan coverage_plan_or_throw(const Eigen::Matrix<double, 4, 3, Eigen::RowMajor>& vertices, double roller_width, double clearance,
                                           double planarity_tolerance) {
  CoveragePlan p;
  check(coverage_plan(vertices, roller_width, clearance, planarity_tolerance, p));
  return p;
}

// ---- filters: Butterworth, moving average, wrench pipeline, smoothing, metrics ----

/// Second-order Butterworth low-pass (scipy `butter(2, …)` coefficients) or any normalised biquad
/// on N channels. The C filter takes its channel count at run time (1…TSK_FILTER_MAX_CHANNELS);
/// here N is fixed at compile time so every step uses fixed-size Eigen vectors. `step` never
/// allocates or throws; a NaN sample returns TSK_ERR_NON_FINITE and leaves `y` untouched.
template <int N>
class Biquad {
  static_assert(N >= 1 && N <= TSK_FILTER_MAX_CHANNELS, "1 ≤ N ≤ TSK_FILTER_MAX_CHANNELS");

 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  /// `init`: TSK_BIQUAD_INIT_ZERO or TSK_BIQUAD_INIT_FIRST_SAMPLE.
  static tsk_status butterworth(double sample_time, double cutoff_hz, int32_t init, Biquad& out) noexcept {
    return tsk_biquad_new_butterworth(sample_time, cutoff_hz, init, N, out.h_.out());
  }
  static Biquad butterworth_or_throw(double sample_time, double cutoff_hz, int32_t init = TSK_BIQUAD_INIT_ZERO) {
    Biquad f;
    check(butterworth(sample_time, cutoff_hz, init, f));
    return f;
  }
  /// scipy-order coefficients (b0, b1, b2), (1, a1, a2).
  static tsk_status from_coefficients(const Eigen::Vector3d& b, const Eigen::Vector3d& a, int32_t init, Biquad& out) noexcept {
    return tsk_biquad_new(b.data(), a.data(), init, N, out.h_.out());
  }
  static Biquad from_coefficients_or_throw(const Eigen::Vector3d& b, const Eigen::Vector3d& a, int32_t init = TSK_BIQUAD_INIT_ZERO) {
    Biquad f;
    check(from_coefficients(b, a, init, f));
    return f;
  }
  tsk_status step(const Vector& x, Vector& y) noexcept { return tsk_biquad_step(h_.get(), x.data(), y.data(), N); }
  tsk_status reset() noexcept { return tsk_biquad_reset(h_.get()); }
  tsk_status coefficients(Eigen::Vector3d& b, Eigen::Vector3d& a) const noexcept { return tsk_biquad_coefficients(h_.get(), b.data(), a.data()); }

 private:
  detail::Handle<tsk_biquad, tsk_biquad_free> h_;
};

/// Moving average over the last `window` samples on N channels (mean of the samples so far
/// until the window fills). The buffer is allocated once, at creation.
template <int N>
class MovingAverage {
  static_assert(N >= 1 && N <= TSK_FILTER_MAX_CHANNELS, "1 ≤ N ≤ TSK_FILTER_MAX_CHANNELS");

 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  static tsk_status create(size_t window, MovingAverage& out) noexcept { return tsk_moving_average_new(window, N, out.h_.out()); }
  static MovingAverage create_or_throw(size_t window) {
    MovingAverage f;
    check(create(window, f));
    return f;
  }
  tsk_status step(const Vector& x, Vector& y) noexcept { return tsk_moving_average_step(h_.get(), x.data(), y.data(), N); }
  tsk_status reset() noexcept { return tsk_moving_average_reset(h_.get()); }

 private:
  detail::Handle<tsk_moving_average, tsk_moving_average_free> h_;
};

/// Critically-damped reference filter with velocity/acceleration limits on N axes (thesis Ch. 8
/// trajectory smoothing). Starts at rest at `initial`.
template <int N>
class CriticallyDamped {
  static_assert(N >= 1 && N <= TSK_FILTER_MAX_CHANNELS, "1 ≤ N ≤ TSK_FILTER_MAX_CHANNELS");

 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  static tsk_status create(const tsk_critically_damped_config& config, const Vector& initial, CriticallyDamped& out) noexcept {
    return tsk_critically_damped_new(&config, initial.data(), N, out.h_.out());
  }
  static CriticallyDamped create_or_throw(const tsk_critically_damped_config& config, const Vector& initial) {
    CriticallyDamped f;
    check(create(config, initial, f));
    return f;
  }
  tsk_status step(const Vector& target, Vector& position, Vector& velocity) noexcept {
    return tsk_critically_damped_step(h_.get(), target.data(), position.data(), velocity.data(), N);
  }
  tsk_status step(const Vector& target, Vector& position) noexcept {
    return tsk_critically_damped_step(h_.get(), target.data(), position.data(), nullptr, N);
  }
  tsk_status reset(const Vector& initial) noexcept { return tsk_critically_damped_reset(h_.get(), initial.data(), N); }

 private:
  detail::Handle<tsk_critically_damped, tsk_critically_damped_free> h_;
};

/// Jerk-limited third-order reference filter on N axes. Starts at rest at `initial`.
template <int N>
class JerkLimited {
  static_assert(N >= 1 && N <= TSK_FILTER_MAX_CHANNELS, "1 ≤ N ≤ TSK_FILTER_MAX_CHANNELS");

 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  static tsk_status create(const tsk_jerk_limited_config& config, const Vector& initial, JerkLimited& out) noexcept {
    return tsk_jerk_limited_new(&config, initial.data(), N, out.h_.out());
  }
  static JerkLimited create_or_throw(const tsk_jerk_limited_config& config, const Vector& initial) {
    JerkLimited f;
    check(create(config, initial, f));
    return f;
  }
  tsk_status step(const Vector& target, Vector& position, Vector& velocity, Vector& acceleration) noexcept {
    return tsk_jerk_limited_step(h_.get(), target.data(), position.data(), velocity.data(), acceleration.data(), N);
  }
  tsk_status step(const Vector& target, Vector& position) noexcept {
    return tsk_jerk_limited_step(h_.get(), target.data(), position.data(), nullptr, nullptr, N);
  }
  tsk_status reset(const Vector& initial) noexcept { return tsk_jerk_limited_reset(h_.get(), initial.data(), N); }

 private:
  detail::Handle<tsk_jerk_limited, tsk_jerk_limited_free> h_;
};

/// Savitzky–Golay weights of one window (scipy `savgol_coeffs(…, pos=eval_at, use='dot')`);
/// `weights` is resized to `window` (offline code: allocates).
inline tsk_status savgol_weights(size_t window, size_t polyorder, size_t deriv, double delta, double eval_at, Eigen::VectorXd& weights) {
  Eigen::VectorXd w(static_cast<Eigen::Index>(window));
  const tsk_status s = tsk_savgol_weights(window, polyorder, deriv, delta, eval_at, w.data(), window);
  if (s == TSK_OK) weights = std::move(w);
  return s;
}

/// Offline Savitzky–Golay smoothing/differentiation with scipy's mode='interp' edges; `y` is
/// resized to x.size() and written only on success.
inline tsk_status savgol_filter(const Eigen::VectorXd& x, size_t window, size_t polyorder, size_t deriv, double delta, Eigen::VectorXd& y) {
  Eigen::VectorXd out(x.size());
  const size_t n = static_cast<size_t>(x.size());
  const tsk_status s = tsk_savgol_filter(x.data(), n, window, polyorder, deriv, delta, out.data(), n);
  if (s == TSK_OK) y = std::move(out);
  return s;
}

/// Kalman filter for a 6-axis F/T signal configured by tsk_ft_kalman_config: the constant or
/// the constant-rate model, counters and last Mahalanobis distance. (FtFilter above is the
/// short constant-model form.)
class FtKalmanFilter {
 public:
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  using Matrix6 = Eigen::Matrix<double, 6, 6>;
  static tsk_ft_kalman_config default_config() noexcept {
    tsk_ft_kalman_config c{};
    tsk_ft_kalman_config_default(&c);
    return c;
  }
  static tsk_status create(const tsk_ft_kalman_config& config, FtKalmanFilter& out) noexcept {
    return tsk_ft_filter_new_with_config(&config, out.h_.out());
  }
  static FtKalmanFilter create_or_throw(const tsk_ft_kalman_config& config) {
    FtKalmanFilter f;
    check(create(config, f));
    return f;
  }
  /// `sample_status`: TSK_SAMPLE_FUSED, TSK_SAMPLE_REJECTED_NON_FINITE or TSK_SAMPLE_REJECTED_OUTLIER.
  tsk_status step(const Vector6& z, Vector6& estimate, int32_t& sample_status) noexcept {
    return tsk_ft_filter_step(h_.get(), z.data(), estimate.data(), &sample_status);
  }
  /// Wrench rate [N/s, N·m/s]; constant-rate model only (else TSK_ERR_INVALID_PARAMETER).
  tsk_status rate(Vector6& rate) const noexcept { return tsk_ft_filter_rate(h_.get(), rate.data()); }
  tsk_status covariance(Matrix6& cov) const noexcept { return tsk_ft_filter_covariance(h_.get(), cov.data()); }
  tsk_status diagnostics(tsk_kalman_diagnostics& d) const noexcept { return tsk_ft_filter_diagnostics(h_.get(), &d); }

 private:
  detail::Handle<tsk_ft_filter, tsk_ft_filter_free> h_;
};

/// Eigen views of a tsk_wrench_output (no copy; column-major like the ABI).
struct WrenchView {
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  using Matrix6 = Eigen::Matrix<double, 6, 6>;
  static Eigen::Map<const Vector6> in_sensor(const tsk_wrench_output& o) noexcept { return Eigen::Map<const Vector6>(o.in_sensor); }
  static Eigen::Map<const Vector6> in_ee(const tsk_wrench_output& o) noexcept { return Eigen::Map<const Vector6>(o.in_ee); }
  static Eigen::Map<const Vector6> in_base(const tsk_wrench_output& o) noexcept { return Eigen::Map<const Vector6>(o.in_base); }
  static Eigen::Map<const Matrix6> cov_sensor(const tsk_wrench_output& o) noexcept { return Eigen::Map<const Matrix6>(o.cov_sensor); }
  static Eigen::Map<const Matrix6> cov_ee(const tsk_wrench_output& o) noexcept { return Eigen::Map<const Matrix6>(o.cov_ee); }
  static Eigen::Map<const Matrix6> cov_base(const tsk_wrench_output& o) noexcept { return Eigen::Map<const Matrix6>(o.cov_base); }
};

/// F/T wrench pipeline: tare, tool gravity, Kalman filter, sensor/EE/base frames with
/// covariances. Poses are Eigen::Matrix4d, whose column-major storage is the ABI's (and
/// libfranka's O_T_EE) layout. `step` never allocates or throws.
class WrenchPipeline {
 public:
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  static tsk_wrench_config default_config() noexcept {
    tsk_wrench_config c{};
    tsk_wrench_config_default(&c);
    return c;
  }
  /// Writes a 4×4 pose into a config or input field.
  static void set_pose(double (&dst)[16], const Eigen::Matrix4d& pose) noexcept {
    Eigen::Map<Eigen::Matrix4d> m(dst);
    m = pose;
  }
  static tsk_status create(const tsk_wrench_config& config, WrenchPipeline& out) noexcept {
    return tsk_wrench_pipeline_new(&config, out.h_.out());
  }
  static WrenchPipeline create_or_throw(const tsk_wrench_config& config) {
    WrenchPipeline p;
    check(create(config, p));
    return p;
  }
  tsk_status step(const tsk_wrench_input& in, tsk_wrench_output& out) noexcept { return tsk_wrench_pipeline_step(h_.get(), &in, &out); }
  tsk_status step(const Vector6& raw_in_sensor, const Eigen::Matrix4d& o_t_ee, tsk_wrench_output& out) noexcept {
    tsk_wrench_input in;
    Eigen::Map<Vector6>(in.raw_in_sensor) = raw_in_sensor;
    set_pose(in.o_t_ee, o_t_ee);
    return step(in, out);
  }
  tsk_status tare(const Vector6& raw_in_sensor, const Eigen::Matrix4d& o_t_ee) noexcept {
    tsk_wrench_input in;
    Eigen::Map<Vector6>(in.raw_in_sensor) = raw_in_sensor;
    set_pose(in.o_t_ee, o_t_ee);
    return tsk_wrench_pipeline_tare(h_.get(), &in);
  }
  tsk_status set_bias(const Vector6& bias) noexcept { return tsk_wrench_pipeline_set_bias(h_.get(), bias.data()); }
  tsk_status bias(Vector6& bias) const noexcept { return tsk_wrench_pipeline_bias(h_.get(), bias.data()); }
  tsk_status diagnostics(tsk_kalman_diagnostics& d) const noexcept { return tsk_wrench_pipeline_diagnostics(h_.get(), &d); }

 private:
  detail::Handle<tsk_wrench_pipeline, tsk_wrench_pipeline_free> h_;
};

/// Filter for libfranka's O_F_ext_hat_K (offset tare, Kalman filter, base and EE frames).
class FrankaWrenchFilter {
 public:
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  static tsk_status create(const tsk_ft_kalman_config& config, FrankaWrenchFilter& out) noexcept {
    return tsk_franka_wrench_filter_new(&config, out.h_.out());
  }
  static FrankaWrenchFilter create_or_throw(const tsk_ft_kalman_config& config) {
    FrankaWrenchFilter f;
    check(create(config, f));
    return f;
  }
  tsk_status tare(const Vector6& o_f_ext_hat_k) noexcept { return tsk_franka_wrench_filter_tare(h_.get(), o_f_ext_hat_k.data()); }
  tsk_status step(const Vector6& o_f_ext_hat_k, const Eigen::Matrix4d& o_t_ee, tsk_wrench_output& out) noexcept {
    return tsk_franka_wrench_filter_step(h_.get(), o_f_ext_hat_k.data(), o_t_ee.data(), &out);
  }
  tsk_status diagnostics(tsk_kalman_diagnostics& d) const noexcept { return tsk_franka_wrench_filter_diagnostics(h_.get(), &d); }

 private:
  detail::Handle<tsk_franka_wrench_filter, tsk_franka_wrench_filter_free> h_;
};

/// Tool mass, centre of mass and bias from static readings: column k of `raw_in_sensor` is
/// sample k's [f; τ], `o_t_ee[k]` its pose. `mounting` may be null (sensor = EE = flange).
/// Offline code: allocates.
inline tsk_status identify_tool(const tsk_wrench_config* mounting, const Eigen::Matrix<double, 6, Eigen::Dynamic>& raw_in_sensor,
                                const std::vector<Eigen::Matrix4d>& o_t_ee, tsk_identified_tool& out) {
  if (static_cast<size_t>(raw_in_sensor.cols()) != o_t_ee.size()) return TSK_ERR_SIZE_MISMATCH;
  std::vector<double> poses(16 * o_t_ee.size());
  for (size_t k = 0; k < o_t_ee.size(); ++k) Eigen::Map<Eigen::Matrix4d>(poses.data() + 16 * k) = o_t_ee[k];
  return tsk_identify_tool(mounting, raw_in_sensor.data(), poses.data(), o_t_ee.size(), &out);
}

/// Pixel → table mapping through four markers (thesis §6.3.1); plain data, copyable.
class TableMapping {
 public:
  /// Column i of `markers_px` is marker i's pixel, in the order of the rectified corners
  /// (0, 0), (0, P), (P, P), (P, 0).
  static tsk_status create(const Eigen::Matrix<double, 2, 4>& markers_px, double rectified_px, double square_side_m, TableMapping& out) noexcept {
    return tsk_table_mapping_new(markers_px.data(), rectified_px, square_side_m, &out.m_);
  }
  static TableMapping create_or_throw(const Eigen::Matrix<double, 2, 4>& markers_px, double rectified_px = TSK_THESIS_RECTIFIED_PX,
                                      double square_side_m = TSK_THESIS_TABLE_SQUARE_M) {
    TableMapping t;
    check(create(markers_px, rectified_px, square_side_m, t));
    return t;
  }
  /// Table coordinates [m] of one pixel (allocation-free).
  tsk_status map(const Eigen::Vector2d& pixel, Eigen::Vector2d& table) const noexcept {
    return tsk_table_mapping_apply(&m_, pixel.data(), 1, table.data());
  }
  /// Image → rectified-pixel homography (h33 = 1).
  Eigen::Matrix3d homography() const noexcept { return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(m_.image_to_rectified); }
  double metres_per_px() const noexcept { return m_.metres_per_px; }
  const tsk_table_mapping& raw() const noexcept { return m_; }

 private:
  tsk_table_mapping m_{};
};

/// Region properties of a closed contour (column k = point k; OpenCV contourArea/moments).
inline tsk_status contour_properties(const Eigen::Matrix<double, 2, Eigen::Dynamic>& xy, tsk_region_properties& out) noexcept {
  return tsk_contour_properties(xy.data(), static_cast<size_t>(xy.cols()), &out);
}

/// NASA-TLX raw and weighted workload (ratings MD, PD, TD, PE, EF, FR; thesis scale 0–21).
inline tsk_status tlx_raw(const Eigen::Matrix<double, 6, 1>& ratings, double scale_max, double& out) noexcept {
  return tsk_tlx_raw(ratings.data(), scale_max, &out);
}
inline tsk_status tlx_weighted(const Eigen::Matrix<double, 6, 1>& ratings, const Eigen::Matrix<double, 6, 1>& weights, double scale_max, double& out) noexcept {
  return tsk_tlx_weighted(ratings.data(), weights.data(), scale_max, &out);
}

/// Contact-force statistics; `desired` may be null.
inline tsk_status force_statistics(const Eigen::VectorXd& samples, const double* desired, tsk_force_statistics& out) noexcept {
  return tsk_force_statistics_of(samples.data(), static_cast<size_t>(samples.size()), desired, &out);
}

/// Thickness statistics of Table 6.2 (n ≥ 2).
inline tsk_status thickness_statistics(const Eigen::VectorXd& heights, tsk_thickness_statistics& out) noexcept {
  return tsk_thickness_statistics_of(heights.data(), static_cast<size_t>(heights.size()), &out);
}

// ---- control: configuration, target bridge, teleoperation ----

/// The whole controller configuration, starting from the Panda defaults for `model`.
inline tsk_status default_controller_config(const Model& model, tsk_controller_config& out) noexcept {
  return tsk_controller_config_default(model.get(), &out);
}
inline tsk_controller_config default_controller_config_or_throw(const Model& model) {
  tsk_controller_config c{};
  check(default_controller_config(model, c));
  return c;
}

/// Simulator settings, starting from the defaults (1 ms, robot adds gravity, no plane).
inline tsk_simulator_config default_simulator_config() noexcept {
  tsk_simulator_config c{};
  tsk_simulator_config_default(&c);
  return c;
}

/// Jerk-limited bridge from low-rate targets to a 1 kHz reference (set_target at any rate,
/// step at 1 kHz; both allocation-free and non-throwing).
class TargetBridge {
 public:
  using Vector3 = Eigen::Vector3d;
  using Vector4 = Eigen::Matrix<double, 4, 1>;  // w, x, y, z
  static tsk_bridge_config default_config() noexcept {
    tsk_bridge_config c{};
    tsk_bridge_config_default(&c);
    return c;
  }
  static tsk_status create(const tsk_bridge_config& config, const Vector3& position, const Vector4& orientation, TargetBridge& out) noexcept {
    return tsk_bridge_new(&config, position.data(), orientation.data(), out.h_.out());
  }
  static TargetBridge create_or_throw(const tsk_bridge_config& config, const Vector3& position, const Vector4& orientation) {
    TargetBridge b;
    check(create(config, position, orientation, b));
    return b;
  }
  tsk_status set_target(const Vector3& position, const Vector4& orientation) noexcept {
    return tsk_bridge_set_target(h_.get(), position.data(), orientation.data());
  }
  tsk_status step(double dt, tsk_reference& out) noexcept { return tsk_bridge_step(h_.get(), dt, &out); }
  /// Copies a reference into a controller input's target fields (pose, twist, acceleration).
  static void to_input(const tsk_reference& r, double time, tsk_control_input& in) noexcept {
    std::copy(std::begin(r.position), std::end(r.position), in.target_position);
    std::copy(std::begin(r.orientation), std::end(r.orientation), in.target_orientation);
    std::copy(std::begin(r.velocity), std::end(r.velocity), in.target_velocity);
    std::copy(std::begin(r.acceleration), std::end(r.acceleration), in.target_acceleration);
    in.target_time = time;
  }
  uint64_t rejected() const noexcept {
    uint64_t n = 0;
    tsk_bridge_rejected(h_.get(), &n);
    return n;
  }

 private:
  detail::Handle<tsk_bridge, tsk_bridge_free> h_;
};

/// Bilateral teleoperation laws (thesis eqs 3.18 and 3.19), diagonal gains.
namespace teleop {
using Vector6 = Eigen::Matrix<double, 6, 1>;
inline tsk_status follower_force(const Vector6& k_r, const Vector6& d_r, double scale, const Vector6& x_m, const Vector6& x_r, const Vector6& xdot_r,
                                 Vector6& f_r) noexcept {
  return tsk_teleop_follower_force(k_r.data(), d_r.data(), scale, x_m.data(), x_r.data(), xdot_r.data(), f_r.data());
}
inline tsk_status leader_feedback(const Vector6& k_m, const Vector6& d_m, const Vector6& f_e, const Vector6& xdot_m, Vector6& u_m) noexcept {
  return tsk_teleop_leader_feedback(k_m.data(), d_m.data(), f_e.data(), xdot_m.data(), u_m.data());
}
}  // namespace teleop

/// Leader → robot mapping with scaling and clutch (§3.3.3).
class TeleopMapping {
 public:
  using Vector3 = Eigen::Vector3d;
  using Vector4 = Eigen::Matrix<double, 4, 1>;
  static tsk_status create(const Eigen::Matrix3d& base_rotation, double position_scale, double orientation_scale, const Vector3& robot_position,
                           const Vector4& robot_orientation, TeleopMapping& out) noexcept {
    return tsk_teleop_mapping_new(base_rotation.data(), position_scale, orientation_scale, robot_position.data(), robot_orientation.data(), out.h_.out());
  }
  tsk_status update(const Vector3& leader_position, const Vector4& leader_orientation, bool clutch_engaged, Vector3& target_position,
                    Vector4& target_orientation) noexcept {
    return tsk_teleop_mapping_update(h_.get(), leader_position.data(), leader_orientation.data(), clutch_engaged, target_position.data(),
                                     target_orientation.data());
  }
  bool engaged() const noexcept {
    bool e = false;
    tsk_teleop_mapping_engaged(h_.get(), &e);
    return e;
  }

 private:
  detail::Handle<tsk_teleop_mapping, tsk_teleop_mapping_free> h_;
};

/// SpaceMouse twist → target pose (eq 7.32).
class SpaceMouse {
 public:
  using Vector3 = Eigen::Vector3d;
  using Vector4 = Eigen::Matrix<double, 4, 1>;
  static tsk_spacemouse_config default_config() noexcept {
    tsk_spacemouse_config c{};
    tsk_spacemouse_config_default(&c);
    return c;
  }
  static tsk_status create(const tsk_spacemouse_config& config, const Vector3& position, const Vector4& orientation, SpaceMouse& out) noexcept {
    return tsk_spacemouse_new(&config, position.data(), orientation.data(), out.h_.out());
  }
  tsk_status update(const Eigen::Matrix<double, 6, 1>& twist, double dt, Vector3& position, Vector4& orientation) noexcept {
    return tsk_spacemouse_update(h_.get(), twist.data(), dt, position.data(), orientation.data());
  }

 private:
  detail::Handle<tsk_spacemouse, tsk_spacemouse_free> h_;
};

// ---- robot loop core (tsk_robot_*): what a 1 kHz robot driver decides ----

/// The built-in Franka Research 3 (franka_description inertials and joint limits, flange
/// fr3_link8, Franka Hand payload). Its joint limits feed the safety layer and the null space.
inline tsk_status fr3_model(Model& out) noexcept {
  tsk_model* h = nullptr;
  const tsk_status s = tsk_model_new_fr3(&h);
  if (s == TSK_OK) out = Model(h);
  return s;
}
inline Model fr3_model_or_throw() {
  Model m;
  check(fr3_model(m));
  return m;
}

/// The loop core's defaults: the robot adds gravity (Franka), the flange is controlled, a 0.1 s
/// clock gap or 20 repeated states are stale, the posture at start is held.
inline tsk_robot_options robot_options_default() noexcept {
  tsk_robot_options o{};
  tsk_robot_options_default(&o);
  return o;
}

/// A robot state in libfranka's field conventions from Eigen values: `o_t_ee` is copied in
/// Eigen's (and libfranka's) column-major order; tau_J and O_F_ext_hat_K are zero.
inline tsk_robot_state robot_state(double time, const Eigen::Matrix<double, 7, 1>& q, const Eigen::Matrix<double, 7, 1>& dq,
                                   const Eigen::Matrix<double, 7, 1>& tau_J_d, const Eigen::Matrix4d& o_t_ee) noexcept {
  tsk_robot_state s{};
  s.time = time;
  std::copy(q.data(), q.data() + 7, s.q);
  std::copy(dq.data(), dq.data() + 7, s.dq);
  std::copy(tau_J_d.data(), tau_J_d.data() + 7, s.tau_J_d);
  std::copy(o_t_ee.data(), o_t_ee.data() + 16, s.O_T_EE);
  return s;
}

/// The robot loop core: state (libfranka fields) in, 7 torques out, through the selected mode
/// (hold, impedance, hybrid, skill, follower), the one controller and its safety layer; owns
/// the phase machine idle → running → compliant stop / error → recovered. `step` and the mode
/// calls never allocate or throw (the libfranka callback uses them); `load_skill` allocates
/// (call it before control starts). Not thread-safe: one driver thread.
class RobotLoop {
 public:
  using Vector3 = Eigen::Vector3d;
  using Vector4 = Eigen::Matrix<double, 4, 1>;  // w, x, y, z
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  using Vector7 = Eigen::Matrix<double, 7, 1>;

  /// `config` nullptr = the controller defaults for `model` (its gravity_compensation is
  /// replaced by `options.gravity`).
  static tsk_status create(const Model& model, const tsk_controller_config* config, const tsk_robot_options& options, RobotLoop& out) noexcept {
    return tsk_robot_new(model.get(), config, &options, out.h_.out());
  }
  static RobotLoop create_or_throw(const Model& model, const tsk_robot_options& options = robot_options_default()) {
    RobotLoop r;
    check(create(model, nullptr, options, r));
    return r;
  }
  static RobotLoop create_or_throw(const Model& model, const tsk_controller_config& config, const tsk_robot_options& options = robot_options_default()) {
    RobotLoop r;
    check(create(model, &config, options, r));
    return r;
  }

  /// Idle → running (hold): seeds the torque-rate limiter from `state.tau_J_d`, target = the pose at `state.q`.
  tsk_status start(const tsk_robot_state& state) noexcept { return tsk_robot_start(h_.get(), &state); }
  /// Compliant stop / error → recovered: re-seeds as start does and holds the current pose.
  tsk_status recover(const tsk_robot_state& state) noexcept { return tsk_robot_recover(h_.get(), &state); }
  /// Back to idle (the driver's control loop ended).
  tsk_status shutdown() noexcept { return tsk_robot_shutdown(h_.get()); }
  /// One cycle: `out.tau` is the torque to send (finite, saturated, rate-limited).
  tsk_status step(const tsk_robot_state& state, tsk_robot_output& out) noexcept { return tsk_robot_step(h_.get(), &state, &out); }

  tsk_status set_hold() noexcept { return tsk_robot_set_hold(h_.get()); }
  tsk_status set_impedance_target(const Vector3& position, const Vector4& orientation) noexcept {
    return tsk_robot_set_impedance_target(h_.get(), position.data(), orientation.data());
  }
  tsk_status set_hybrid(const Vector3& position, const Vector4& orientation, const Vector6& desired_wrench) noexcept {
    return tsk_robot_set_hybrid(h_.get(), position.data(), orientation.data(), desired_wrench.data());
  }
  /// A follower target stamped `time` on the robot clock [s].
  tsk_status set_follow_target(const Vector3& position, const Vector4& orientation, double time) noexcept {
    return tsk_robot_set_follow_target(h_.get(), position.data(), orientation.data(), time);
  }
  /// Copies `skill` for playback (allocates).
  tsk_status load_skill(const Skill& skill) noexcept { return tsk_robot_load_skill(h_.get(), skill.get()); }
  /// Plays the loaded skill from the current pose to `goal_position` / `goal_orientation`.
  tsk_status set_skill(const Vector3& goal_position, const Vector4& goal_orientation) noexcept {
    return tsk_robot_set_skill(h_.get(), goal_position.data(), goal_orientation.data());
  }
  /// Plays the loaded skill to its demonstrated goal.
  tsk_status play_skill() noexcept { return tsk_robot_set_skill(h_.get(), nullptr, nullptr); }
  tsk_status request_stop() noexcept { return tsk_robot_request_stop(h_.get()); }
  /// The driver saw a robot error (a libfranka ControlException).
  tsk_status report_error() noexcept { return tsk_robot_report_error(h_.get()); }

  /// Pose of the controlled frame at `q` (4×4; Eigen's column-major layout is libfranka's).
  tsk_status controlled_pose(const Vector7& q, Eigen::Matrix4d& o_t_ee) noexcept { return tsk_robot_controlled_pose(h_.get(), q.data(), o_t_ee.data()); }
  /// |p_model − p(O_T_EE)| at the last start / recovery [m] (NaN when O_T_EE was no transform).
  tsk_status start_frame_mismatch(double& out) const noexcept { return tsk_robot_start_frame_mismatch(h_.get(), &out); }

  /// The torque of an output as an Eigen vector (a view, no copy).
  static Eigen::Map<const Vector7> torque(const tsk_robot_output& out) noexcept { return Eigen::Map<const Vector7>(out.tau); }
  tsk_robot* get() const noexcept { return h_.get(); }

 private:
  detail::Handle<tsk_robot, tsk_robot_free> h_;
};


// ---- LCM: publishers, subscribers, log files (liblcm inside the library) ----
//
// Two ways to put teleskill's messages on LCM from C++:
//  - teleskill's transport: LcmPublisher (a controller step) and LcmRobotPublisher (a robot-loop
//    cycle) encode into preallocated slots and publish from a thread of their own — push() never
//    blocks, allocates or throws (the 1 kHz path);
//  - liblcm directly: the lcm-gen C++ types of lcm_types/ are installed with the package
//    (#include <teleskill/robot_state_t.hpp>, target teleskill::lcmtypes_cpp), so lab code publishes
//    them with its own lcm::LCM, and LcmLog::write_message / LcmLog::read_message take any lcm-gen type.
// Either way the bytes are LCM's (one codec, checked against lcm-gen), so any LCM peer reads them.

/// Counters of a publisher (messages, not cycles).
using LcmStats = tsk_lcm_stats;

/// tsk_lcm_publisher: one controller step → robot_state_t, controller_status_t, wrench_t on
/// <prefix>ROBOT_STATE / CONTROLLER_STATUS / WRENCH. `url` empty: LCM_DEFAULT_URL, else LCM's default.
class LcmPublisher {
 public:
  static tsk_status create(const std::string& url, const std::string& prefix, size_t queue_capacity, LcmPublisher& out) noexcept {
    return tsk_lcm_publisher_new(url.empty() ? nullptr : url.c_str(), prefix.c_str(), queue_capacity, out.h_.out());
  }
  static LcmPublisher create_or_throw(const std::string& url, const std::string& prefix = "TSK_", size_t queue_capacity = 4096) {
    LcmPublisher p;
    check(create(url, prefix, queue_capacity, p));
    return p;
  }
  /// Queues one step (`utime` [µs since the Unix epoch]); TSK_ERR_LCM_QUEUE_FULL when dropped (counted).
  tsk_status push_control(int64_t utime, const tsk_control_input& in, const tsk_control_output& out) noexcept {
    return tsk_lcm_publisher_push_control(h_.get(), utime, &in, &out);
  }
  /// Queues the step `controller` just made; controller_status_t then carries its counters
  /// (cycles, late/missed cycles, compute times) instead of NaN.
  tsk_status push_control(int64_t utime, const Controller& controller, const tsk_control_input& in, const tsk_control_output& out) noexcept {
    return tsk_lcm_publisher_push_controller(h_.get(), utime, controller.get(), &in, &out);
  }
  /// Pins the publisher thread to CPU `cpu` (-1: the calling thread's current CPU; see
  /// tsk_lcm_publisher_pin_cpu for why sharing the control core makes a push cheaper).
  tsk_status pin_cpu(int32_t cpu = -1) noexcept { return tsk_lcm_publisher_pin_cpu(h_.get(), cpu); }
  tsk_status stats(LcmStats& out) const noexcept { return tsk_lcm_publisher_stats(h_.get(), &out); }
  tsk_status flush(int32_t timeout_ms) const noexcept { return tsk_lcm_publisher_flush(h_.get(), timeout_ms); }
  void flush_or_throw(int32_t timeout_ms = 5000) const { check(flush(timeout_ms)); }
  explicit operator bool() const noexcept { return static_cast<bool>(h_); }

 private:
  detail::Handle<tsk_lcm_publisher, tsk_lcm_publisher_free> h_;
};

/// tsk_lcm_robot_publisher: one robot-loop cycle (the tsk_robot_state given to tsk_robot_step and
/// the tsk_robot_output it wrote) → robot_state_t, controller_status_t (with the step's measured
/// compute time), wrench_t. `period` [s]: late / missed cycles.
class LcmRobotPublisher {
 public:
  static tsk_status create(const std::string& url, const std::string& prefix, size_t queue_capacity, double period,
                           LcmRobotPublisher& out) noexcept {
    return tsk_lcm_robot_publisher_new(url.empty() ? nullptr : url.c_str(), prefix.c_str(), queue_capacity, period, out.h_.out());
  }
  static LcmRobotPublisher create_or_throw(const std::string& url, const std::string& prefix = "TSK_", size_t queue_capacity = 4096,
                                           double period = 1e-3) {
    LcmRobotPublisher p;
    check(create(url, prefix, queue_capacity, period, p));
    return p;
  }
  /// Queues one cycle (`utime` 0: the wall clock). Never blocks, allocates or throws.
  tsk_status push(int64_t utime, const tsk_robot_state& state, const tsk_robot_output& output) noexcept {
    return tsk_lcm_robot_publisher_push(h_.get(), utime, &state, &output);
  }
  tsk_status stats(LcmStats& out) const noexcept { return tsk_lcm_robot_publisher_stats(h_.get(), &out); }
  tsk_status flush(int32_t timeout_ms) const noexcept { return tsk_lcm_robot_publisher_flush(h_.get(), timeout_ms); }
  void flush_or_throw(int32_t timeout_ms = 5000) const { check(flush(timeout_ms)); }
  explicit operator bool() const noexcept { return static_cast<bool>(h_); }

 private:
  detail::Handle<tsk_lcm_robot_publisher, tsk_lcm_robot_publisher_free> h_;
};

/// tsk_lcm_target_subscriber: the newest valid cartesian_target_t on `channel` and its age.
/// poll() returns TSK_ERR_LCM_NO_MESSAGE until a valid target arrived.
class LcmTargetSubscriber {
 public:
  static tsk_status create(const std::string& url, const std::string& channel, LcmTargetSubscriber& out) noexcept {
    return tsk_lcm_target_subscriber_new(url.empty() ? nullptr : url.c_str(), channel.c_str(), out.h_.out());
  }
  static LcmTargetSubscriber create_or_throw(const std::string& url, const std::string& channel) {
    LcmTargetSubscriber s;
    check(create(url, channel, s));
    return s;
  }
  /// Waits up to `timeout_ms`; `age_s` = now − utime [s]; `rejected` counts refused messages.
  tsk_status poll(int32_t timeout_ms, tsk_lcm_target& out, double& age_s, uint64_t& rejected) noexcept {
    return tsk_lcm_target_subscriber_poll(h_.get(), timeout_ms, &out, &age_s, &rejected);
  }

 private:
  detail::Handle<tsk_lcm_target_subscriber, tsk_lcm_target_subscriber_free> h_;
};

/// tsk_lcm_teleop_subscriber: the newest valid teleop_state_t on `channel`, with its age by the
/// sender's clock and by this machine's monotonic clock since arrival.
class LcmTeleopSubscriber {
 public:
  static tsk_status create(const std::string& url, const std::string& channel, LcmTeleopSubscriber& out) noexcept {
    return tsk_lcm_teleop_subscriber_new(url.empty() ? nullptr : url.c_str(), channel.c_str(), out.h_.out());
  }
  static LcmTeleopSubscriber create_or_throw(const std::string& url, const std::string& channel) {
    LcmTeleopSubscriber s;
    check(create(url, channel, s));
    return s;
  }
  tsk_status poll(int32_t timeout_ms, tsk_lcm_teleop_state& out, tsk_lcm_message_age& age, uint64_t& rejected) noexcept {
    return tsk_lcm_teleop_subscriber_poll(h_.get(), timeout_ms, &out, &age, &rejected);
  }

 private:
  detail::Handle<tsk_lcm_teleop_subscriber, tsk_lcm_teleop_subscriber_free> h_;
};

/// One event of an LCM log.
struct LcmEvent {
  std::string channel;
  int64_t timestamp_us = 0;
  std::vector<uint8_t> data;
};

/// tsk_lcm_log: an LCM log file through liblcm's eventlog (read by lcm-logplayer, lcm-spy,
/// lcm::LogFile, Python lcm.EventLog). Not for the 1 kHz path (reading allocates).
class LcmLog {
 public:
  static tsk_status open_write(const std::string& path, LcmLog& out) noexcept { return tsk_lcm_log_open_write(path.c_str(), out.h_.out()); }
  static tsk_status open_read(const std::string& path, LcmLog& out) noexcept { return tsk_lcm_log_open_read(path.c_str(), out.h_.out()); }
  static LcmLog open_write_or_throw(const std::string& path) {
    LcmLog l;
    check(open_write(path, l));
    return l;
  }
  static LcmLog open_read_or_throw(const std::string& path) {
    LcmLog l;
    check(open_read(path, l));
    return l;
  }
  /// Appends encoded bytes (a teleskill type unless `any_type`).
  tsk_status write(const std::string& channel, int64_t timestamp_us, const uint8_t* data, size_t len, bool any_type = false) noexcept {
    return tsk_lcm_log_write(h_.get(), channel.c_str(), timestamp_us, data, len, any_type ? 1 : 0);
  }
  /// Appends an lcm-gen C++ message (anything with getEncodedSize() and encode(buf, offset, max)).
  template <class Msg>
  tsk_status write_message(const std::string& channel, int64_t timestamp_us, const Msg& msg) {
    const int n = msg.getEncodedSize();
    if (n <= 0) return TSK_ERR_LCM_DECODE;
    std::vector<uint8_t> buf(static_cast<size_t>(n));
    if (msg.encode(buf.data(), 0, n) != n) return TSK_ERR_LCM_DECODE;
    return write(channel, timestamp_us, buf.data(), buf.size());
  }
  /// The next event (TSK_ERR_LCM_END_OF_LOG at the end); buffers grow to the event's size.
  tsk_status read_next(LcmEvent& out) {
    if (chan_.empty()) chan_.resize(64);
    if (data_.empty()) data_.resize(4096);
    for (;;) {
      size_t cl = 0, dl = 0;
      int64_t ts = 0;
      tsk_status s = tsk_lcm_log_read_next(h_.get(), chan_.data(), chan_.size(), &cl, &ts, data_.data(), data_.size(), &dl);
      if (s == TSK_ERR_LCM_BUFFER_TOO_SMALL) {
        chan_.resize(std::max(chan_.size(), cl + 1));
        data_.resize(std::max(data_.size(), dl));
        continue;
      }
      if (s != TSK_OK) return s;
      out.channel.assign(chan_.data(), cl);
      out.timestamp_us = ts;
      out.data.assign(data_.begin(), data_.begin() + static_cast<std::ptrdiff_t>(dl));
      return TSK_OK;
    }
  }
  /// Decodes an event's bytes as an lcm-gen C++ type (TSK_ERR_LCM_DECODE: another type, or truncated).
  template <class Msg>
  static tsk_status read_message(const LcmEvent& event, Msg& out) {
    const int n = static_cast<int>(event.data.size());
    return out.decode(event.data.data(), 0, n) == n ? TSK_OK : TSK_ERR_LCM_DECODE;
  }

 private:
  detail::Handle<tsk_lcm_log, tsk_lcm_log_free> h_;
  std::vector<char> chan_;
  std::vector<uint8_t> data_;
};

// ---------------------------------------------------------------------------------------------
// Learned policies (thesis Ch. 8): an ONNX model checked against its spec, and the 1 kHz
// executor (bounds → N-step buffer → stale-policy watchdog → jerk-limited target bridge).

/// An ONNX policy (tract, pure Rust) checked against its spec file at load. Inference
/// allocates: run it in a policy thread, or give it to PolicyExecutor::start.
class Policy {
 public:
  static tsk_status load(const std::string& model, const std::string& spec, Policy& out) noexcept {
    return tsk_policy_load(model.c_str(), spec.c_str(), out.h_.out());
  }
  static Policy load_or_throw(const std::string& model, const std::string& spec) {
    Policy p;
    check(load(model, spec, p));
    return p;
  }
  tsk_status info(tsk_policy_info& out) const noexcept { return tsk_policy_get_info(h_.get(), &out); }
  /// One inference; `image` holds the image inputs' pixels (Σ C·H·W in [0, 1]) or is empty
  /// to use the image callback.
  tsk_status infer(const tsk_policy_observation& obs, const std::vector<float>& image, tsk_policy_action& out) noexcept {
    return tsk_policy_infer(h_.get(), &obs, image.empty() ? nullptr : image.data(), image.size(), &out);
  }
  tsk_status set_image_callback(tsk_policy_image_fn fn, void* user) noexcept { return tsk_policy_set_image_callback(h_.get(), fn, user); }
  tsk_policy* get() const noexcept { return h_.get(); }

 private:
  friend class PolicyExecutor;
  detail::Handle<tsk_policy, tsk_policy_free> h_;
};

/// The 1 kHz side of a learned policy. `step` never blocks, allocates or throws; `submit` may
/// be called from one other thread (your own policy) while the loop steps.
class PolicyExecutor {
 public:
  using Pose = Eigen::Matrix<double, 7, 1>;  ///< position [m] + quaternion (w, x, y, z)
  static tsk_policy_executor_config default_config(double period, size_t steps) noexcept {
    tsk_policy_executor_config c{};
    tsk_policy_executor_config_default(period, steps, &c);
    return c;
  }
  static tsk_status create(const tsk_policy_executor_config& config, const Pose& start, double t0, PolicyExecutor& out) noexcept {
    return tsk_policy_executor_new(&config, start.data(), t0, out.h_.out());
  }
  static PolicyExecutor create_or_throw(const tsk_policy_executor_config& config, const Pose& start, double t0 = 0.0) {
    PolicyExecutor e;
    check(create(config, start, t0, e));
    return e;
  }
  /// Moves `policy` into the executor's policy thread (empty afterwards, on success only).
  tsk_status start(Policy& policy) noexcept {
    tsk_policy* p = policy.h_.get();
    tsk_status s = tsk_policy_executor_start(h_.get(), &p);
    if (s == TSK_OK) policy.h_.release_to_owner();
    return s;
  }
  tsk_status submit(const tsk_policy_action& action) noexcept { return tsk_policy_executor_submit(h_.get(), &action); }
  tsk_status check_action(const tsk_policy_action& action) const noexcept { return tsk_policy_executor_check(h_.get(), &action); }
  tsk_status step(const tsk_policy_observation& obs, double dt, tsk_policy_reference& out) noexcept {
    return tsk_policy_executor_step(h_.get(), &obs, dt, &out);
  }
  tsk_status counters(tsk_policy_counters& out) const noexcept { return tsk_policy_executor_get_counters(h_.get(), &out); }

 private:
  detail::Handle<tsk_policy_executor, tsk_policy_executor_free> h_;
};

}  // namespace teleskill

#endif  // TELESKILL_HPP
