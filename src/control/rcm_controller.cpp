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
    : model_(&model), params_(params), data_(model) {
  if (model.nq() != kJoints) {
    std::ostringstream msg;
    msg << "RcmController needs a " << kJoints << "-joint arm, the model has " << model.nq();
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
  if (const std::string error = params.validate(); !error.empty()) {
    throw std::invalid_argument("RcmControllerParams: " + error);
  }
  q_lower_ = model.positionLower();
  q_upper_ = model.positionUpper();
  qd_max_ = model.velocityLimit();
  J_i_.setZero();
  J_ip1_.setZero();
}

bool RcmController::initialise(const Vector7d& q, double lambda0) {
  if (!q.allFinite() || std::isnan(lambda0)) return false;
  lambda_ = std::clamp(lambda0, 0.0, 1.0);
  q_rest_ = params_.q_rest ? *params_.q_rest : q;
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
  std::string error = params.validate();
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
  const auto refuse = [&out](RcmStatus status) {
    out.status = status;
    out.qd.setZero();
    out.dq.setZero();
    out.lambda_dot = 0.0;
    out.velocity_scale = 0.0;
    return status;
  };

  // --- Input checks: nothing below may run on bad input.
  if (!initialised_) return refuse(RcmStatus::NotInitialised);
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

  // --- λ: the paper's feedback, the trocar projected onto the shaft (not x_RCM, reference §1.8), in [0, 1].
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
  const Matrix38d J_rcm = rcmJacobian(J_i_, J_ip1_, x_i, x_ip1, lambda);
  const Matrix47d J_t = taskJacobian(params_.projection, T_camera.linear(), J_ip1_);
  const Matrix78d J_cp = compositeJacobian(J_t, J_rcm);
  svd_cp_.compute(J_cp, Eigen::ComputeFullU | Eigen::ComputeFullV);
  out.min_singular_value = svd_cp_.singularValues()[kJoints - 1];

  // --- [q̇; λ̇] = J_cp^# u (eq. pid), damped least squares from the SVD.
  Vector8d x;
  if (!params_.rcm_priority) {
    dampedLeastSquaresSolve(svd_cp_, params_.damping, u, x);
  } else {
    // RCM first: x_r = J_RCM^# u_RCM; the task acts in the null space N of J_RCM:
    // x = x_r + (J_t' N)^# (u_t − J_t' x_r), J_t' = [J_t 0]. (The authors' variant omitted the J_t' x_r
    // compensation and the projection of J_t', reference §1.6.)
    const Eigen::Vector3d u_rcm = u.tail<3>();
    Vector8d x_rcm;
    svd_rcm_.compute(J_rcm, Eigen::ComputeFullU | Eigen::ComputeFullV);
    dampedLeastSquaresSolve(svd_rcm_, params_.damping, u_rcm, x_rcm);
    const Eigen::Matrix<double, 8, 3> V_r = svd_rcm_.matrixV().leftCols<3>();
    const Eigen::Matrix<double, 8, 8> N_rcm = Eigen::Matrix<double, 8, 8>::Identity() - V_r * V_r.transpose();
    const Eigen::Matrix<double, 4, 8> J_task = J_cp.topRows<4>();
    const Eigen::Matrix<double, 4, 8> J_task_projected = J_task * N_rcm;
    svd_task_.compute(J_task_projected, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Vector4d u_task = u.head<4>() - J_task * x_rcm;
    Vector8d x_task;
    dampedLeastSquaresSolve(svd_task_, params_.damping, u_task, x_task);
    x = x_rcm + N_rcm * x_task;
  }

  // --- Secondary objective in the exact null space of J_cp: v₈ v₈ᵀ [k_rest (q_rest − q); 0].
  if (params_.nullspace_gain > 0.0) {
    Vector8d z;
    z << params_.nullspace_gain * (q_rest_ - in.q), 0.0;
    const Vector8d v_null = svd_cp_.matrixV().col(kJoints);
    x += v_null * v_null.dot(z);
  }
  if (!x.allFinite()) return refuse(RcmStatus::NumericalFailure);

  // --- Limits, by one uniform scale s of [q̇; λ̇] so the motion keeps its direction (and the RCM row).
  double scale = 1.0;
  for (int j = 0; j < kJoints; ++j) {
    const double qd_limit = params_.velocity_limit_fraction * qd_max_[j];
    const double speed = std::abs(x[j]);
    if (speed > qd_limit) {
      scale = std::min(scale, qd_limit / speed);
      out.limits |= kLimitVelocity;
    }
  }
  for (int j = 0; j < kJoints; ++j) {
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
  out.qd = x.head<kJoints>();
  out.lambda_dot = x[kJoints];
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

}  // namespace pivot::control
