#pragma once
/// @file
/// The kinematic pieces of the RCM task controller (paper §Task Control with Remote Center of Motion
/// Objective), as free functions: RCM point (eq. lambda), λ feedback, RCM Jacobian (eq. dx_RCM), task Jacobian
/// (eqs. proj, task_jac) and the composite Jacobian (eq. task_jac), for any serial arm of n joints
/// (robot::kMaxJoints at most). The unknowns are always [q̇ (n); λ̇ (1)]. Matrices have a dynamic number of
/// columns stored inline (at most kMaxJoints + 1): nothing allocates, nothing throws.

#include <pivot/control/homography_task.hpp>
#include <pivot/robot/joint_vector.hpp>

#include <Eigen/Core>

namespace pivot::control {

/// Largest number of unknowns [q̇; λ̇].
inline constexpr int kMaxUnknowns = robot::kMaxJoints + 1;

/// A geometric link Jacobian, 6 × n, rows [v; ω].
using LinkJacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, robot::kMaxJoints>;
/// J_RCM of eq. (dx_RCM), 3 × (n + 1).
using RcmJacobian = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, kMaxUnknowns>;
/// J_t of eq. (task_jac), 4 × n.
using TaskJacobian = Eigen::Matrix<double, 4, Eigen::Dynamic, Eigen::ColMajor, 4, robot::kMaxJoints>;
/// J_cp of eq. (task_jac), 7 × (n + 1): square for n = 6 (no null space), one null direction per joint above 6.
using CompositeJacobian = Eigen::Matrix<double, 7, Eigen::Dynamic, Eigen::ColMajor, 7, kMaxUnknowns>;
/// [q̇; λ̇], size n + 1.
using UnknownVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxUnknowns, 1>;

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

/// eq. (dx_RCM): J_RCM = [J_i^v + λ (J_{i+1}^v − J_i^v), x_{i+1} − x_i] (3 × (n + 1)), so that
/// ẋ_RCM = J_RCM [q̇; λ̇] (world frame).
/// @param[in] J_i, J_ip1  world-frame geometric Jacobians (6 × n) of the links at x_i and x_{i+1} (rows [v; ω],
///                        reference point at the link origin); only the v rows are used
/// @warning J_i and J_ip1 have the same number of columns n.
template <class JacI, class JacIp1>
RcmJacobian rcmJacobian(const Eigen::MatrixBase<JacI>& J_i, const Eigen::MatrixBase<JacIp1>& J_ip1,
                        const Eigen::Vector3d& x_i, const Eigen::Vector3d& x_ip1, double lambda) {
  const Eigen::Index n = J_i.cols();
  RcmJacobian J(3, n + 1);
  J.leftCols(n) = J_i.template topRows<3>() + lambda * (J_ip1.template topRows<3>() - J_i.template topRows<3>());
  J.col(n) = x_ip1 - x_i;
  return J;
}

/// eqs. (proj) and (task_jac): J_t = P blkdiag(ᶜR_W, ᶜR_W) J_{i+1} (4 × n): joint velocities → the selected
/// rows of the camera's body twist [v; ω] (camera frame).
/// @param[in] R_world_camera  ᵂR_C, the camera orientation in the world
/// @param[in] J_ip1           world-frame geometric Jacobian (6 × n) of the camera optical frame (rows [v; ω])
template <class JacIp1>
TaskJacobian taskJacobian(Projection projection, const Eigen::Matrix3d& R_world_camera,
                          const Eigen::MatrixBase<JacIp1>& J_ip1) {
  const Eigen::Index n = J_ip1.cols();
  LinkJacobian J_body(6, n);
  J_body.topRows<3>().noalias() = R_world_camera.transpose() * J_ip1.template topRows<3>();
  J_body.bottomRows<3>().noalias() = R_world_camera.transpose() * J_ip1.template bottomRows<3>();
  TaskJacobian J_t(4, n);
  J_t.noalias() = projectionMatrix(projection) * J_body;
  return J_t;
}

/// eq. (task_jac): J_cp = [J_t 0_{4×1}; J_RCM] (7 × (n + 1)).
/// @warning J_rcm has one column more than J_t.
template <class JacT, class JacRcm>
CompositeJacobian compositeJacobian(const Eigen::MatrixBase<JacT>& J_t, const Eigen::MatrixBase<JacRcm>& J_rcm) {
  const Eigen::Index n = J_t.cols();
  CompositeJacobian J(7, n + 1);
  J.topLeftCorner(4, n) = J_t;
  J.topRightCorner<4, 1>().setZero();
  J.bottomRows<3>() = J_rcm;
  return J;
}

}  // namespace pivot::control
