#include <pivot/control/damped_least_squares.hpp>
#include <pivot/control/rcm_controller.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace pivot::control {

const char* toString(RcmMode mode) {
  switch (mode) {
    case RcmMode::Error: return "error";
    case RcmMode::Velocity: return "velocity";
  }
  return "unknown mode";
}

const char* toString(RcmStatus status) {
  switch (status) {
    case RcmStatus::Ok: return "ok";
    case RcmStatus::NotInitialised: return "controller not initialised";
    case RcmStatus::WrongJointCount: return "joint vector size does not match the arm's joint count";
    case RcmStatus::NonFiniteInput: return "non-finite joint positions, task input or trocar position";
    case RcmStatus::InvalidTimeStep: return "time step not in (0, max_dt]";
    case RcmStatus::KinematicsFailure: return "forward kinematics or Jacobian failed";
    case RcmStatus::TaskErrorTooLarge: return "task error (or task velocity) above its bound";
    case RcmStatus::RcmErrorTooLarge: return "predicted RCM error above its bound";
    case RcmStatus::NumericalFailure: return "non-finite controller solution";
  }
  return "unknown controller status";
}

namespace {
bool nonNegativeFinite(const Vector7d& v) { return v.allFinite() && (v.array() >= 0.0).all(); }
bool positiveFinite(double x) { return std::isfinite(x) && x > 0.0; }

/// Smallest number of joints: 4 task rows + 3 RCM rows need n + 1 ≥ 7 unknowns.
constexpr int kMinJoints = 6;

/// Basis of (n + 1)-vectors, at most 7 (the rows of J_cp).
using RowBasis = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxUnknowns, 7>;

/// Orthonormal basis (columns of @p E) of the row space of @p A, by Gram–Schmidt with one re-orthogonalisation
/// pass ("twice is enough"); a row within 1e-12 of the span of the previous ones adds nothing. Allocation-free.
template <class Mat>
void rowSpaceBasis(const Eigen::MatrixBase<Mat>& A, RowBasis& E) {
  E.resize(A.cols(), A.rows());
  Eigen::Index rank = 0;
  for (Eigen::Index r = 0; r < A.rows(); ++r) {
    UnknownVector v = A.row(r).transpose();
    const double norm0 = v.norm();
    for (int pass = 0; pass < 2; ++pass) {
      for (Eigen::Index k = 0; k < rank; ++k) v -= E.col(k).dot(v) * E.col(k);
    }
    const double norm = v.norm();
    if (!(norm > 1e-12 * norm0) || norm == 0.0) continue;
    E.col(rank++) = v / norm;
  }
  E.conservativeResize(Eigen::NoChange, rank);
}

/// v ← v − E Eᵀ v: the component of v orthogonal to the span of E's orthonormal columns.
template <class Vec>
void removeSpan(const RowBasis& E, Eigen::MatrixBase<Vec>& v) {
  for (Eigen::Index k = 0; k < E.cols(); ++k) v -= E.col(k).dot(v) * E.col(k);
}
}  // namespace

std::string RcmControllerParams::validate() const {
  if (!nonNegativeFinite(Kp)) return "Kp must be finite and >= 0";
  if (!nonNegativeFinite(Ki)) return "Ki must be finite and >= 0";
  if (!nonNegativeFinite(Kd)) return "Kd must be finite and >= 0";
  if (!std::isfinite(derivative_filter_time_constant) || derivative_filter_time_constant < 0.0) {
    return "derivative_filter_time_constant must be finite and >= 0";
  }
  if (!nonNegativeFinite(integral_limit)) return "integral_limit must be finite and >= 0";
  if (!std::isfinite(damping) || damping < 0.0) return "damping (mu) must be finite and >= 0";
  if (projection != Projection::Pa && projection != Projection::Pb) return "projection must be Pa or Pb";
  if (q_rest && q_rest->size() == 0) return "q_rest must not be empty";
  if (!std::isfinite(nullspace_gain) || nullspace_gain < 0.0) return "nullspace_gain must be finite and >= 0";
  if (q_rest && !q_rest->allFinite()) return "q_rest must be finite";
  if (!std::isfinite(joint_position_margin) || joint_position_margin < 0.0) {
    return "joint_position_margin must be finite and >= 0";
  }
  if (!positiveFinite(velocity_limit_fraction) || velocity_limit_fraction > 1.0) {
    return "velocity_limit_fraction must be in (0, 1]";
  }
  if (!positiveFinite(max_predicted_rcm_error)) return "max_predicted_rcm_error must be finite and > 0";
  if (!positiveFinite(max_task_error)) return "max_task_error must be finite and > 0";
  if (!positiveFinite(max_task_velocity)) return "max_task_velocity must be finite and > 0";
  if (!positiveFinite(max_dt)) return "max_dt must be finite and > 0";
  return {};
}

RcmController::RcmController(const robot::RobotModel& model, const robot::EndoscopeLinks& scope,
                             const RcmControllerParams& params)
    : model_(&model), n_(model.nq()), params_(params), data_(model) {
  if (n_ < kMinJoints || n_ > robot::kMaxJoints) {
    std::ostringstream msg;
    msg << "RcmController needs an arm of " << kMinJoints << " to " << robot::kMaxJoints
        << " joints (4 task rows + 3 RCM rows need n + 1 >= 7 unknowns); '" << model.robotName() << "' has "
        << n_;
    throw std::invalid_argument(msg.str());
  }
  const auto link_i = model.findLink(scope.link_i);
  const auto link_optical = model.findLink(scope.link_optical);
  if (!link_i || !link_optical) {
    throw std::invalid_argument("RcmController: links '" + scope.link_i + "' and '" + scope.link_optical +
                                "' must be on the chain of '" + model.robotName() + "'");
  }
  link_i_ = *link_i;
  link_optical_ = *link_optical;
  if (const std::string error = checkArmParams(params); !error.empty()) {
    throw std::invalid_argument("RcmControllerParams: " + error);
  }
  q_lower_ = model.positionLower();
  q_upper_ = model.positionUpper();
  qd_max_ = model.velocityLimit();
  q_rest_.setZero(n_);
  J_i_.setZero(6, n_);
  J_ip1_.setZero(6, n_);
  J_rcm_.setZero(3, n_ + 1);
  J_cp_.setZero(7, n_ + 1);
  svd_cp_ = Eigen::JacobiSVD<CompositeJacobian>(7, n_ + 1, Eigen::ComputeFullU | Eigen::ComputeFullV);
  svd_rcm_ = Eigen::JacobiSVD<RcmJacobian>(3, n_ + 1, Eigen::ComputeFullU | Eigen::ComputeFullV);
  svd_task_ = decltype(svd_task_)(4, n_ + 1, Eigen::ComputeFullU | Eigen::ComputeFullV);
}

std::string RcmController::checkArmParams(const RcmControllerParams& params) const {
  std::string error = params.validate();
  if (error.empty() && params.q_rest && params.q_rest->size() != n_) {
    error = "q_rest must have " + std::to_string(n_) + " entries (the arm's joints), not " +
            std::to_string(params.q_rest->size());
  }
  return error;
}

double RcmController::minSingularValue() const {
  if (!have_J_cp_) return 0.0;
  Eigen::JacobiSVD<CompositeJacobian> svd(J_cp_);  // singular values only
  return svd.singularValues()[6];
}

bool RcmController::initialise(const Eigen::Ref<const Eigen::VectorXd>& q, double lambda0) {
  if (q.size() != n_ || !q.allFinite() || std::isnan(lambda0)) return false;
  lambda_ = std::clamp(lambda0, 0.0, 1.0);
  if (params_.q_rest) {
    q_rest_ = *params_.q_rest;
  } else {
    q_rest_ = q;
  }
  resetTaskState();
  initialised_ = true;
  return true;
}

void RcmController::resetTaskState() {
  integral_.setZero();
  previous_error_.setZero();
  derivative_.setZero();
  has_previous_error_ = false;
}

std::string RcmController::setParams(const RcmControllerParams& params) {
  std::string error = checkArmParams(params);
  if (!error.empty()) return error;
  const bool projection_changed = params.projection != params_.projection;
  params_ = params;
  if (params_.q_rest) q_rest_ = *params_.q_rest;
  if (projection_changed) resetTaskState();
  return error;
}

RcmStatus RcmController::step(const RcmStepInput& in, RcmStepOutput& out) {
  out = RcmStepOutput{};
  out.q_command = in.q;
  const auto refuse = [&out, &in](RcmStatus status) {
    out.status = status;
    out.qd.setZero(in.q.size());
    out.dq.setZero(in.q.size());
    out.lambda_dot = 0.0;
    out.velocity_scale = 0.0;
    return status;
  };

  // --- Input checks: nothing below may run on bad input.
  if (!initialised_) return refuse(RcmStatus::NotInitialised);
  if (in.q.size() != n_) return refuse(RcmStatus::WrongJointCount);
  if (!in.q.allFinite() || !in.task_camera.allFinite() || !in.p_trocar_world.allFinite()) {
    return refuse(RcmStatus::NonFiniteInput);
  }
  if (!(in.dt > 0.0) || !(in.dt <= params_.max_dt)) return refuse(RcmStatus::InvalidTimeStep);

  // --- Kinematics at the measured q.
  const robot::RobotModel& model = *model_;
  if (robot::forwardKinematics(model, data_, in.q) != robot::KinematicsStatus::Ok ||
      robot::linkJacobian(model, data_, link_i_, J_i_) != robot::KinematicsStatus::Ok ||
      robot::linkJacobian(model, data_, link_optical_, J_ip1_) != robot::KinematicsStatus::Ok) {
    return refuse(RcmStatus::KinematicsFailure);
  }
  const Eigen::Vector3d x_i = data_.linkPose(link_i_).translation();
  const Eigen::Isometry3d& T_camera = data_.linkPose(link_optical_);
  const Eigen::Vector3d x_ip1 = T_camera.translation();

  // --- λ: the paper's feedback, the trocar projected onto the shaft (not x_RCM as in the authors' code,
  // docs/method.md §D1), in [0, 1].
  double lambda = lambda_;
  if (params_.lambda_feedback) lambda = lambdaFromTrocar(x_i, x_ip1, in.p_trocar_world);
  if (lambda < 0.0 || lambda > 1.0) out.limits |= kLimitLambda;
  lambda = std::clamp(lambda, 0.0, 1.0);
  out.lambda = lambda;
  out.p_rcm_world = rcmPoint(x_i, x_ip1, lambda);  // eq. (lambda)
  const Eigen::Vector3d e_rcm = in.p_trocar_world - out.p_rcm_world;
  out.rcm_error = e_rcm.norm();

  // --- e^p = [P e_t'; e_RCM] (eqs. projection, pid).
  const Eigen::Matrix<double, 4, 6> P = projectionMatrix(params_.projection);
  const Vector4d task_selected = P * in.task_camera;
  Vector7d e_p;
  e_p << task_selected, e_rcm;
  out.error = e_p;
  const double task_bound = in.mode == RcmMode::Error ? params_.max_task_error : params_.max_task_velocity;
  if (!(task_selected.norm() <= task_bound)) return refuse(RcmStatus::TaskErrorTooLarge);

  // --- Desired velocities u of the 7 rows of eq. (task_jac); the PID of eq. (pid) on candidate state.
  // The RCM rows respond with unit gain (ẋ_RCM is the row's output), so Kp_RCM dt ≤ 1 is a dead-beat cap.
  Vector7d Kp = params_.Kp;
  Kp.tail<3>() = Kp.tail<3>().cwiseMin(1.0 / in.dt);
  Vector7d u;
  Vector7d integral = integral_;
  Vector7d derivative = Vector7d::Zero();  // no kick on the first step after a reset
  if (in.mode == RcmMode::Error) {
    integral = (integral_ + e_p * in.dt).cwiseMax(-params_.integral_limit).cwiseMin(params_.integral_limit);
    if (has_previous_error_) {
      const double a = params_.derivative_filter_time_constant / (params_.derivative_filter_time_constant + in.dt);
      derivative = a * derivative_ + (1.0 - a) * (e_p - previous_error_) / in.dt;
    }
    u = Kp.cwiseProduct(e_p) + params_.Ki.cwiseProduct(integral) + params_.Kd.cwiseProduct(derivative);
  } else {
    // Teleoperation: the twist is the task velocity itself; the RCM keeps its proportional correction.
    u << task_selected, Kp.tail<3>().cwiseProduct(e_rcm);
  }

  // --- Jacobians: eqs. (dx_RCM), (proj), (task_jac).
  J_rcm_ = rcmJacobian(J_i_, J_ip1_, x_i, x_ip1, lambda);
  J_cp_ = compositeJacobian(taskJacobian(params_.projection, T_camera.linear(), J_ip1_), J_rcm_);
  have_J_cp_ = true;

  // --- [q̇; λ̇] = J_cp^# u (eq. pid), damped least squares.
  UnknownVector x(n_ + 1);
  if (!params_.rcm_priority) {
    solve(u, x);
  } else {
    solveRcmPriority(u, x);
  }
  // --- Secondary objective in the exact null space of J_cp (none for n = 6: J_cp is square).
  if (params_.nullspace_gain > 0.0 && n_ + 1 > 7) addNullSpaceObjective(in.q, x);
  if (!x.allFinite()) return refuse(RcmStatus::NumericalFailure);

  // --- Limits, by one uniform scale s of [q̇; λ̇] so the motion keeps its direction (and the RCM row).
  double scale = 1.0;
  for (int j = 0; j < n_; ++j) {
    const double qd_limit = params_.velocity_limit_fraction * qd_max_[j];
    const double speed = std::abs(x[j]);
    if (speed > qd_limit) {
      scale = std::min(scale, qd_limit / speed);
      out.limits |= kLimitVelocity;
    }
  }
  for (int j = 0; j < n_; ++j) {
    const double step_j = scale * in.dt * x[j];
    if (step_j == 0.0) continue;
    // Room left before the margin in the direction of motion; none left (or already past it) stops the arm.
    const double room = step_j > 0.0 ? (q_upper_[j] - params_.joint_position_margin) - in.q[j]
                                     : in.q[j] - (q_lower_[j] + params_.joint_position_margin);
    const double needed = std::abs(step_j);
    if (needed > room) {
      scale *= std::max(room, 0.0) / needed;
      out.limits |= kLimitPosition;
    }
  }
  x *= scale;
  out.velocity_scale = scale;
  out.qd = x.head(n_);
  out.lambda_dot = x[n_];
  out.dq = in.dt * out.qd;
  out.q_command = in.q + out.dq;
  const double lambda_next_raw = lambda + in.dt * out.lambda_dot;
  if (lambda_next_raw < 0.0 || lambda_next_raw > 1.0) out.limits |= kLimitLambda;
  out.lambda_next = std::clamp(lambda_next_raw, 0.0, 1.0);

  // --- Feasibility: the RCM error predicted after the step (the authors' check, but before any state change).
  if (robot::forwardKinematics(model, data_, out.q_command) != robot::KinematicsStatus::Ok) {
    return refuse(RcmStatus::KinematicsFailure);
  }
  const Eigen::Vector3d x_rcm_next =
      rcmPoint(data_.linkPose(link_i_).translation(), data_.linkPose(link_optical_).translation(), out.lambda_next);
  out.rcm_error_predicted = (in.p_trocar_world - x_rcm_next).norm();
  if (!(out.rcm_error_predicted <= params_.max_predicted_rcm_error)) {
    out.q_command = in.q;
    return refuse(RcmStatus::RcmErrorTooLarge);
  }

  // --- Commit: only an accepted step changes the controller state.
  lambda_ = out.lambda_next;
  if (in.mode == RcmMode::Error) {
    integral_ = integral;
    previous_error_ = e_p;
    derivative_ = derivative;
    has_previous_error_ = true;
  } else {
    has_previous_error_ = false;  // the next Error step starts without a derivative kick
    derivative_.setZero();
  }
  out.status = RcmStatus::Ok;
  return RcmStatus::Ok;
}

void RcmController::solve(const Vector7d& u, UnknownVector& x) {
  // μ > 0 (the paper's 5e-4): Jᵀ (J Jᵀ + μ² I)⁻¹ u, the same damped pseudo-inverse as the SVD form, from a
  // 7 × 7 Cholesky factorisation. μ = 0: the SVD form (a rank-deficient J has no Cholesky factor).
  if (params_.damping > 0.0 && dampedLeastSquaresSolveCholesky(J_cp_, params_.damping, u, x, llt_cp_)) return;
  svd_cp_.compute(J_cp_, Eigen::ComputeFullU | Eigen::ComputeFullV);
  dampedLeastSquaresSolve(svd_cp_, params_.damping, u, x);
}

void RcmController::solveRcmPriority(const Vector7d& u, UnknownVector& x) {
  // RCM first: x_r = J_RCM^# u_RCM; the task acts in the null space N = I − E Eᵀ of J_RCM (E an orthonormal
  // basis of its row space): x = x_r + N (J_t' N)^# (u_t − J_t' x_r), J_t' = [J_t 0] the task rows of J_cp.
  // (The authors' variant omitted the J_t' x_r compensation and the projection of J_t'; docs/method.md §D11.)
  const Eigen::Index m = n_ + 1;
  const Eigen::Vector3d u_rcm = u.tail<3>();
  UnknownVector x_rcm(m);
  if (!(params_.damping > 0.0 && dampedLeastSquaresSolveCholesky(J_rcm_, params_.damping, u_rcm, x_rcm, llt_rcm_))) {
    svd_rcm_.compute(J_rcm_, Eigen::ComputeFullU | Eigen::ComputeFullV);
    dampedLeastSquaresSolve(svd_rcm_, params_.damping, u_rcm, x_rcm);
  }
  RowBasis E;
  rowSpaceBasis(J_rcm_, E);
  ProjectedTaskJacobian J_task_projected = J_cp_.topRows<4>();
  for (int r = 0; r < 4; ++r) {
    auto row = J_task_projected.row(r).transpose();
    removeSpan(E, row);  // J_t' N: N is symmetric
  }
  const Vector4d u_task = u.head<4>() - J_cp_.topRows<4>().lazyProduct(x_rcm);
  UnknownVector x_task(m);
  if (!(params_.damping > 0.0 &&
        dampedLeastSquaresSolveCholesky(J_task_projected, params_.damping, u_task, x_task, llt_task_))) {
    svd_task_.compute(J_task_projected, Eigen::ComputeFullU | Eigen::ComputeFullV);
    dampedLeastSquaresSolve(svd_task_, params_.damping, u_task, x_task);
  }
  removeSpan(E, x_task);  // N x_task
  x = x_rcm + x_task;
}

void RcmController::addNullSpaceObjective(const robot::JointVector& q, UnknownVector& x) {
  // N z with z = [k_rest (q_rest − q); 0] and N = I − E Eᵀ the projector onto the null space of J_cp (E an
  // orthonormal basis of its row space): the objective moves the joints without changing the 7 task rows.
  UnknownVector z(n_ + 1);
  z.head(n_) = params_.nullspace_gain * (q_rest_ - q);
  z[n_] = 0.0;
  RowBasis E;
  rowSpaceBasis(J_cp_, E);
  removeSpan(E, z);
  x += z;
}

}  // namespace pivot::control
