#pragma once
/// @file
/// The kinematic pieces of the RCM task controller (paper §Task Control with Remote Center of Motion
/// Objective), as free functions over fixed-size matrices: RCM point (eq. lambda), λ feedback, RCM Jacobian
/// (eq. dx_RCM), task Jacobian (eqs. proj, task_jac) and the composite Jacobian (eq. task_jac).
/// No allocation, no exceptions. The unknowns are always [q̇ (7); λ̇ (1)].

#include <pivot/control/homography_task.hpp>

#include <Eigen/Core>

namespace pivot::control {

/// The controller is written for a 7-joint arm (KUKA LBR Med 7): fixed-size matrices keep it allocation-free.
inline constexpr int kJoints = 7;

using Matrix67d = Eigen::Matrix<double, 6, kJoints>;  ///< a geometric link Jacobian, rows [v; ω]
using Matrix38d = Eigen::Matrix<double, 3, kJoints + 1>;
using Matrix47d = Eigen::Matrix<double, 4, kJoints>;
using Matrix78d = Eigen::Matrix<double, 7, kJoints + 1>;

/// eq. (lambda): x_RCM = x_i + λ (x_{i+1} − x_i).
inline Eigen::Vector3d rcmPoint(const Eigen::Vector3d& x_i, const Eigen::Vector3d& x_ip1, double lambda) {
  return x_i + lambda * (x_ip1 - x_i);
}

/// The paper's λ feedback: the trocar projected onto the shaft line,
/// λ = (x_{i+1} − x_i)ᵀ (x_trocar − x_i) / ‖x_{i+1} − x_i‖² (unclamped).
/// @warning x_i ≠ x_{i+1} (the shaft has a length).
inline double lambdaFromTrocar(const Eigen::Vector3d& x_i, const Eigen::Vector3d& x_ip1,
                               const Eigen::Vector3d& x_trocar) {
  const Eigen::Vector3d shaft = x_ip1 - x_i;
  return shaft.dot(x_trocar - x_i) / shaft.squaredNorm();
}

/// eq. (dx_RCM): J_RCM = [J_i^v + λ (J_{i+1}^v − J_i^v), x_{i+1} − x_i] (3 × 8), so that
/// ẋ_RCM = J_RCM [q̇; λ̇] (world frame).
/// @param[in] J_i, J_ip1  world-frame geometric Jacobians of the links at x_i and x_{i+1} (rows [v; ω],
///                        reference point at the link origin); only the v rows are used
inline Matrix38d rcmJacobian(const Matrix67d& J_i, const Matrix67d& J_ip1, const Eigen::Vector3d& x_i,
                             const Eigen::Vector3d& x_ip1, double lambda) {
  Matrix38d J;
  J.leftCols<kJoints>() = J_i.topRows<3>() + lambda * (J_ip1.topRows<3>() - J_i.topRows<3>());
  J.col(kJoints) = x_ip1 - x_i;
  return J;
}

/// eqs. (proj) and (task_jac): J_t = P blkdiag(ᶜR_W, ᶜR_W) J_{i+1} (4 × 7): joint velocities → the selected
/// rows of the camera's body twist [v; ω] (camera frame).
/// @param[in] R_world_camera  ᵂR_C, the camera orientation in the world
/// @param[in] J_ip1           world-frame geometric Jacobian of the camera optical frame (rows [v; ω])
inline Matrix47d taskJacobian(Projection projection, const Eigen::Matrix3d& R_world_camera, const Matrix67d& J_ip1) {
  Matrix67d J_body;
  J_body.topRows<3>() = R_world_camera.transpose() * J_ip1.topRows<3>();
  J_body.bottomRows<3>() = R_world_camera.transpose() * J_ip1.bottomRows<3>();
  return projectionMatrix(projection) * J_body;
}

/// eq. (task_jac): J_cp = [J_t 0_{4×1}; J_RCM] (7 × 8).
inline Matrix78d compositeJacobian(const Matrix47d& J_t, const Matrix38d& J_rcm) {
  Matrix78d J;
  J.topLeftCorner<4, kJoints>() = J_t;
  J.topRightCorner<4, 1>().setZero();
  J.bottomRows<3>() = J_rcm;
  return J;
}

}  // namespace pivot::control
