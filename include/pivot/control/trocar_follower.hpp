#pragma once
/// @file
/// Trocar following (beyond the paper; docs/method.md, "Trocar following"): the RCM target moves with the
/// patient's port using only what a real arm measures. The external joint torques are mapped to the
/// lateral force of the abdominal wall on the shaft at the RCM point by least squares on J_cᵀ F = τ_ext
/// (J_c = the q̇ block of J_RCM, eq. dx_RCM), low-pass filtered, passed through a dead band and an
/// admittance gain: ṗ_target = K_a · deadband(F_lat). The wall pulls the shaft towards the port, so the
/// target moves towards it and the force falls. Off (not stepped) = the paper's fixed RCM.
///
/// Usage (each control period, before the RcmController step that uses in.p_trocar_world):
///   pivot::control::TrocarFollower follower;                 // TrocarFollowerParams for options
///   follower.reset(p_trocar);                                // where the RCM was initialised
///   in.p_trocar_world = follower.step({J_i, J_ip1, x_i, x_ip1, lambda, tau_ext, dt}, out);
/// Pure maths: no allocation, no exceptions.

#include <pivot/control/rcm_jacobian.hpp>
#include <pivot/robot/joint_vector.hpp>

#include <Eigen/Core>

#include <string>

namespace pivot::control {


struct TrocarFollowerParams {
  /// K_a: target speed per newton of lateral force beyond the dead band (m/(N·s)). With the wall's
  /// stiffness k the deviation decays at the rate k K_a (500 N/m × 0.01 = 5 /s: τ = 0.2 s, fast against
  /// breathing at 0.2 Hz).
  double admittance_m_per_n_s = 0.01;
  /// Lateral forces below this (N) move nothing. A dead band makes the follower hysteretic: the shaft may stay
  /// anywhere within d / k of the port (0.3 mm at 0.15 N and 500 N/m). Without one (0) the true RCM deviation
  /// halves in the realistic world, but some seeds no longer converge (docs/method.md §trocar-following). Keep it
  /// above the bias of a real arm's τ_ext (payload, friction).
  double dead_band_n = 0.15;
  /// Time constant of the first-order low-pass on the force estimate (s).
  double filter_time_constant_s = 0.05;
  /// Target speed limit (m/s).
  double max_speed_m_per_s = 0.01;
  /// The target stays within this distance of where following started (m): a wrong torque estimate
  /// cannot walk the RCM away.
  double max_offset_m = 0.015;
  /// Regularisation ε of the least squares (J_c J_cᵀ + ε I) F = J_c τ (m²).
  double regularisation = 1e-8;
  /// Empty when valid, else the first parameter at fault.
  std::string validate() const;
};

/// J_c = ∂x_RCM/∂q, 3 × n.
using ContactJacobian = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, robot::kMaxJoints>;

/// Any serial arm of n joints (J_i, J_ip1 6 × n, tau_ext n entries).
struct TrocarFollowerInput {
  LinkJacobian J_i;                       ///< world-frame geometric Jacobian at x_i (rows [v; ω]), 6 × n
  LinkJacobian J_ip1;                     ///< world-frame geometric Jacobian at x_{i+1}, 6 × n
  Eigen::Vector3d x_i = Eigen::Vector3d::Zero();
  Eigen::Vector3d x_ip1 = Eigen::Vector3d::Zero();
  double lambda = 1.0;                    ///< the controller's λ: the RCM point on the shaft
  robot::JointVector tau_ext;             ///< measured external joint torques (N·m), n entries
  double dt = 0.005;                      ///< s
};

enum class TrocarFollowerStatus {
  Ok = 0,
  InvalidInput,   ///< non-finite input, sizes that disagree or dt ≤ 0: the target holds
  InDeadBand,     ///< the filtered lateral force is inside the dead band: the target holds
  AtOffsetLimit,  ///< moving, clamped at max_offset_m
};
const char* toString(TrocarFollowerStatus status);

struct TrocarFollowerOutput {
  TrocarFollowerStatus status = TrocarFollowerStatus::InvalidInput;
  Eigen::Vector3d force_world = Eigen::Vector3d::Zero();           ///< least-squares F (N), this step
  Eigen::Vector3d lateral_force_world = Eigen::Vector3d::Zero();   ///< filtered, lateral to the shaft (N)
  Eigen::Vector3d velocity_world = Eigen::Vector3d::Zero();        ///< ṗ_target (m/s)
  Eigen::Vector3d p_target_world = Eigen::Vector3d::Zero();        ///< the new RCM target (m)
};

/// The lateral force estimate alone: F = argmin ‖J_cᵀ F − τ‖² + ε‖F‖², J_c = ∂x_RCM/∂q (3 × 7).
Eigen::Vector3d forceFromExternalTorque(const ContactJacobian& J_c, const robot::JointVector& tau_ext,
                                        double regularisation);

class TrocarFollower {
 public:
  /// @throws std::invalid_argument when @p params is invalid (params.validate()).
  explicit TrocarFollower(const TrocarFollowerParams& params = {});
  /// Starts following from @p p_target_world (the initialised RCM): clears the filter.
  void reset(const Eigen::Vector3d& p_target_world);
  /// One control period. @return the RCM target to use (unchanged on InvalidInput / InDeadBand).
  const Eigen::Vector3d& step(const TrocarFollowerInput& in, TrocarFollowerOutput& out);
  const Eigen::Vector3d& target() const { return target_; }
  const TrocarFollowerParams& params() const { return params_; }

 private:
  TrocarFollowerParams params_;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d target_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d filtered_ = Eigen::Vector3d::Zero();
};

}  // namespace pivot::control
