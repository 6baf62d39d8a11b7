#include <pivot/robot/kinematics.hpp>

#include "kdl_chain.hpp"

#include <kdl/frames.hpp>

namespace pivot::robot {
namespace {

Eigen::Isometry3d toEigen(const KDL::Frame& f) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = f.M(r, c);
    T.translation()[r] = f.p[r];
  }
  return T;
}

Eigen::Vector3d toEigen(const KDL::Vector& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

const char* toString(KinematicsStatus status) {
  switch (status) {
    case KinematicsStatus::Ok: return "ok";
    case KinematicsStatus::WrongJointCount: return "joint vector size does not match the robot's joint count";
    case KinematicsStatus::NonFiniteInput: return "joint vector contains NaN or Inf";
    case KinematicsStatus::WrongJacobianSize: return "Jacobian output is not 6 x nq";
    case KinematicsStatus::InvalidLink: return "link id is not on the chain";
  }
  return "unknown kinematics status";
}

KinematicsData::KinematicsData(const RobotModel& model)
    : link_pose_world_(static_cast<std::size_t>(model.numLinks()), Eigen::Isometry3d::Identity()),
      joint_axis_world_(static_cast<std::size_t>(model.nq()), Eigen::Vector3d::UnitZ()),
      joint_origin_world_(static_cast<std::size_t>(model.nq()), Eigen::Vector3d::Zero()),
      joint_first_link_(static_cast<std::size_t>(model.nq()), 0),
      joint_prismatic_(static_cast<std::size_t>(model.nq()), false) {
  const auto& segment_joint = model.segmentJointIndex();
  for (std::size_t s = 0; s < segment_joint.size(); ++s) {
    if (segment_joint[s] < 0) continue;
    const auto j = static_cast<std::size_t>(segment_joint[s]);
    joint_first_link_[j] = static_cast<int>(s) + 1;  // segment s moves link s+1 and everything after it
    joint_prismatic_[j] = kdlChain(model).getSegment(static_cast<unsigned>(s)).getJoint().getType() ==
                          KDL::Joint::TransAxis;
  }
}

KinematicsStatus forwardKinematics(const RobotModel& model, KinematicsData& data,
                                   const Eigen::Ref<const Eigen::VectorXd>& q) {
  if (q.size() != model.nq()) return KinematicsStatus::WrongJointCount;
  if (!q.allFinite()) return KinematicsStatus::NonFiniteInput;

  const auto& segment_joint = model.segmentJointIndex();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  data.link_pose_world_[0] = T;
  for (std::size_t s = 0; s < segment_joint.size(); ++s) {
    const KDL::Segment& segment = kdlChain(model).getSegment(static_cast<unsigned>(s));
    const int j = segment_joint[s];
    if (j >= 0) {
      const auto ju = static_cast<std::size_t>(j);
      // KDL holds the joint axis and origin in the parent link frame.
      data.joint_axis_world_[ju] = T.linear() * toEigen(segment.getJoint().JointAxis());
      data.joint_origin_world_[ju] = T * toEigen(segment.getJoint().JointOrigin());
    }
    T = T * toEigen(segment.pose(j >= 0 ? q[j] : 0.0));
    data.link_pose_world_[s + 1] = T;
  }
  return KinematicsStatus::Ok;
}

KinematicsStatus linkJacobian(const RobotModel& model, const KinematicsData& data, LinkId link,
                              Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> J) {
  if (J.cols() != model.nq()) return KinematicsStatus::WrongJacobianSize;
  if (link < 0 || link >= model.numLinks()) return KinematicsStatus::InvalidLink;
  const Eigen::Vector3d p_link = data.link_pose_world_[static_cast<std::size_t>(link)].translation();
  for (int j = 0; j < model.nq(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (data.joint_first_link_[ju] > link) {
      J.col(j).setZero();
      continue;
    }
    const Eigen::Vector3d& z = data.joint_axis_world_[ju];
    if (data.joint_prismatic_[ju]) {
      J.col(j) << z, Eigen::Vector3d::Zero();
    } else {
      J.col(j) << z.cross(p_link - data.joint_origin_world_[ju]), z;
    }
  }
  return KinematicsStatus::Ok;
}

}  // namespace pivot::robot
