#pragma once
/// @file
/// Allocation-free forward kinematics and geometric Jacobians over a RobotModel
/// (Pinocchio-style: an immutable model, a preallocated workspace, free functions).

#include <pivot/robot/robot_model.hpp>

#include <Eigen/Geometry>

#include <vector>

namespace pivot::robot {

enum class KinematicsStatus {
  Ok = 0,
  WrongJointCount,     ///< q.size() != model.nq()
  NonFiniteInput,      ///< q contains NaN or Inf
  WrongJacobianSize,   ///< J is not 6 × nq
  InvalidLink,         ///< link id outside [0, numLinks)
};

/// A short English description of @p status, for logs and error messages.
const char* toString(KinematicsStatus status);

/// Preallocated workspace for one RobotModel. Holds the result of the last forwardKinematics call.
class KinematicsData {
 public:
  explicit KinematicsData(const RobotModel& model);

  /// World pose of link @p link (world = the chain's base link).
  /// @warning forwardKinematics must have been called first; @p link must be valid.
  const Eigen::Isometry3d& linkPose(LinkId link) const { return link_pose_world_[static_cast<std::size_t>(link)]; }

 private:
  friend KinematicsStatus forwardKinematics(const RobotModel&, KinematicsData&,
                                            const Eigen::Ref<const Eigen::VectorXd>&);
  friend KinematicsStatus linkJacobian(const RobotModel&, const KinematicsData&, LinkId,
                                       Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>>);

  std::vector<Eigen::Isometry3d> link_pose_world_;   // numLinks
  std::vector<Eigen::Vector3d> joint_axis_world_;    // nq, unit
  std::vector<Eigen::Vector3d> joint_origin_world_;  // nq
  std::vector<int> joint_first_link_;                // nq: first link moved by the joint
  std::vector<bool> joint_prismatic_;                // nq
};

/// Computes the world pose of every link on the chain at joint positions @p q (rad / m).
/// @param[in]  model  the robot
/// @param[out] data   workspace built for @p model; link poses and joint axes are updated
/// @param[in]  q      joint positions, size model.nq()
/// Never allocates, never throws. On a non-Ok status @p data is unchanged.
KinematicsStatus forwardKinematics(const RobotModel& model, KinematicsData& data,
                                   const Eigen::Ref<const Eigen::VectorXd>& q);

/// Geometric Jacobian of link @p link in the world frame, reference point at the link origin,
/// rows [v; ω]: [v; ω] = J q̇.
/// @param[out] J  6 × nq; columns of joints that do not move the link are zero.
/// @warning forwardKinematics must have been called first (the Jacobian is at that q).
KinematicsStatus linkJacobian(const RobotModel& model, const KinematicsData& data, LinkId link,
                              Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> J);

}  // namespace pivot::robot
