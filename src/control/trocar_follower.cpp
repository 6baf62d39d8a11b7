#include <pivot/control/trocar_follower.hpp>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pivot::control {

std::string TrocarFollowerParams::validate() const {
  auto bad = [](double v) { return !std::isfinite(v) || v < 0.0; };
  if (bad(admittance_m_per_n_s)) return "admittance_m_per_n_s must be finite and >= 0";
  if (bad(dead_band_n)) return "dead_band_n must be finite and >= 0";
  if (bad(filter_time_constant_s)) return "filter_time_constant_s must be finite and >= 0";
  if (bad(max_speed_m_per_s)) return "max_speed_m_per_s must be finite and >= 0";
  if (bad(max_offset_m)) return "max_offset_m must be finite and >= 0";
  if (!(regularisation > 0.0) || !std::isfinite(regularisation)) return "regularisation must be finite and > 0";
  return "";
}

const char* toString(TrocarFollowerStatus status) {
  switch (status) {
    case TrocarFollowerStatus::Ok: return "ok";
    case TrocarFollowerStatus::InvalidInput: return "invalid_input";
    case TrocarFollowerStatus::InDeadBand: return "in_dead_band";
    case TrocarFollowerStatus::AtOffsetLimit: return "at_offset_limit";
  }
  return "unknown";
}

Eigen::Vector3d forceFromExternalTorque(const ContactJacobian& J_c, const robot::JointVector& tau_ext,
                                        double regularisation) {
  // Normal equations of min ‖J_cᵀ F − τ‖² + ε‖F‖²: (J_c J_cᵀ + ε I) F = J_c τ.
  const Eigen::Matrix3d A = J_c * J_c.transpose() + regularisation * Eigen::Matrix3d::Identity();
  const Eigen::Vector3d b = J_c * tau_ext;
  return A.ldlt().solve(b);
}

TrocarFollower::TrocarFollower(const TrocarFollowerParams& params) : params_(params) {
  if (const std::string error = params.validate(); !error.empty()) throw std::invalid_argument("TrocarFollower: " + error);
}

void TrocarFollower::reset(const Eigen::Vector3d& p_target_world) {
  origin_ = p_target_world;
  target_ = p_target_world;
  filtered_.setZero();
}

const Eigen::Vector3d& TrocarFollower::step(const TrocarFollowerInput& in, TrocarFollowerOutput& out) {
  out = TrocarFollowerOutput{};
  out.p_target_world = target_;
  const Eigen::Vector3d shaft = in.x_ip1 - in.x_i;
  const Eigen::Index n = in.J_i.cols();
  if (n < 1 || in.J_ip1.cols() != n || in.tau_ext.size() != n || !(in.dt > 0.0) || !std::isfinite(in.dt) ||
      !std::isfinite(in.lambda) || !in.tau_ext.allFinite() || !in.J_i.allFinite() || !in.J_ip1.allFinite() ||
      !shaft.allFinite() || shaft.norm() < 1e-9) {
    out.status = TrocarFollowerStatus::InvalidInput;
    return target_;
  }
  // J_c: the q̇ block of J_RCM (eq. dx_RCM) at the controller's λ, the shaft point at the trocar.
  const RcmJacobian J_rcm = rcmJacobian(in.J_i, in.J_ip1, in.x_i, in.x_ip1, in.lambda);
  const ContactJacobian J_c = J_rcm.leftCols(n);
  out.force_world = forceFromExternalTorque(J_c, in.tau_ext, params_.regularisation);
  const Eigen::Vector3d axis = shaft.normalized();
  const Eigen::Vector3d lateral = out.force_world - axis * axis.dot(out.force_world);
  const double tau = params_.filter_time_constant_s;
  const double alpha = tau > 0.0 ? 1.0 - std::exp(-in.dt / tau) : 1.0;
  filtered_ += alpha * (lateral - filtered_);
  out.lateral_force_world = filtered_;
  const double magnitude = filtered_.norm();
  if (magnitude <= params_.dead_band_n) {
    out.status = TrocarFollowerStatus::InDeadBand;
    return target_;
  }
  // Continuous dead band: the speed grows from 0 at its edge.
  Eigen::Vector3d velocity = params_.admittance_m_per_n_s * (magnitude - params_.dead_band_n) / magnitude * filtered_;
  const double speed = velocity.norm();
  if (speed > params_.max_speed_m_per_s) velocity *= params_.max_speed_m_per_s / speed;
  Eigen::Vector3d next = target_ + in.dt * velocity;
  out.status = TrocarFollowerStatus::Ok;
  const Eigen::Vector3d offset = next - origin_;
  if (offset.norm() > params_.max_offset_m) {
    next = origin_ + offset * (params_.max_offset_m / offset.norm());
    out.status = TrocarFollowerStatus::AtOffsetLimit;
  }
  out.velocity_world = (next - target_) / in.dt;
  target_ = next;
  out.p_target_world = target_;
  return target_;
}

}  // namespace pivot::control
