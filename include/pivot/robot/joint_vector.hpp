#pragma once
/// @file
/// Joint-space vectors of any serial arm without heap allocation: Eigen vectors of dynamic size (the
/// robot's DOF, from its URDF) stored inline up to kMaxJoints. The real-time path (joint state in →
/// command out) uses these, so a control tick allocates nothing whatever the arm.

#include <Eigen/Core>

namespace pivot::robot {

/// Largest number of actuated joints a chain may have (RobotModel refuses more).
inline constexpr int kMaxJoints = 12;

/// q, q̇, τ of an arm: size = its DOF (≤ kMaxJoints), inline storage.
using JointVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxJoints, 1>;

}  // namespace pivot::robot
