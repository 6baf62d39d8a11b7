#include <pivot/robot/robot_model.hpp>

#include "kdl_chain.hpp"

#include <kdl/frames.hpp>
#include <kdl/joint.hpp>
#include <kdl/segment.hpp>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

namespace pivot::robot {
namespace {

KDL::Frame toKdl(const urdf::Pose& pose) {
  double x = 0, y = 0, z = 0, w = 1;
  pose.rotation.getQuaternion(x, y, z, w);
  return KDL::Frame(KDL::Rotation::Quaternion(x, y, z, w),
                    KDL::Vector(pose.position.x, pose.position.y, pose.position.z));
}

// The URDF joint as a KDL segment (the kdl_parser convention: the joint's axis and origin expressed in
// the parent link frame, f_tip = the joint's origin transform).
KDL::Segment toSegment(const urdf::Joint& joint, const std::string& child_link, const std::string& source) {
  const KDL::Frame origin = toKdl(joint.parent_to_joint_origin_transform);
  KDL::Vector axis(joint.axis.x, joint.axis.y, joint.axis.z);
  switch (joint.type) {
    case urdf::Joint::FIXED:
      return KDL::Segment(child_link, KDL::Joint(joint.name, KDL::Joint::None), origin);
    case urdf::Joint::REVOLUTE:
    case urdf::Joint::CONTINUOUS:
    case urdf::Joint::PRISMATIC: {
      const double norm = axis.Norm();
      if (!(norm > 1e-12) || !std::isfinite(norm)) {
        throw ModelError(source + ": joint '" + joint.name + "' has a zero or invalid axis");
      }
      axis = axis / norm;  // URDF allows non-unit axes (e.g. "0 0 0.01"); KDL needs unit axes
      const auto type = joint.type == urdf::Joint::PRISMATIC ? KDL::Joint::TransAxis : KDL::Joint::RotAxis;
      return KDL::Segment(child_link, KDL::Joint(joint.name, origin.p, origin.M * axis, type), origin);
    }
    default:
      throw ModelError(source + ": joint '" + joint.name +
                       "' has a type pivot does not support on a serial chain (floating or planar)");
  }
}

}  // namespace

RobotModel RobotModel::fromUrdfFile(const std::string& urdf_path, const std::string& base_link,
                                    const std::string& tip_link) {
  std::ifstream file(urdf_path);
  if (!file) throw ModelError("cannot open robot description '" + urdf_path + "'");
  std::stringstream text;
  text << file.rdbuf();
  if (file.bad()) throw ModelError("cannot read robot description '" + urdf_path + "'");
  return fromUrdfString(text.str(), base_link, tip_link, urdf_path);
}

RobotModel RobotModel::fromUrdfString(const std::string& urdf_xml, const std::string& base_link,
                                      const std::string& tip_link, const std::string& source_name) {
  if (urdf_xml.find_first_not_of(" \t\r\n") == std::string::npos) {
    throw ModelError(source_name + ": robot description is empty");
  }
  const urdf::ModelInterfaceSharedPtr urdf_model = urdf::parseURDF(urdf_xml);
  if (!urdf_model) {
    throw ModelError(source_name + ": not a valid URDF (malformed XML or missing <robot>, links or joints)");
  }
  if (!urdf_model->getLink(base_link)) {
    throw ModelError(source_name + ": unknown base link '" + base_link + "'");
  }
  if (!urdf_model->getLink(tip_link)) {
    throw ModelError(source_name + ": unknown tip link '" + tip_link + "'");
  }

  // Walk from the tip up to the base; a chain that never reaches the base does not connect.
  std::vector<urdf::JointConstSharedPtr> joints_tip_to_base;
  for (urdf::LinkConstSharedPtr link = urdf_model->getLink(tip_link); link->name != base_link;) {
    const urdf::JointConstSharedPtr joint = link->parent_joint;
    const urdf::LinkConstSharedPtr parent = link->getParent();
    if (!joint || !parent) {
      throw ModelError(source_name + ": no chain connects base link '" + base_link + "' to tip link '" +
                       tip_link + "' ('" + tip_link + "' is not a descendant of '" + base_link + "')");
    }
    joints_tip_to_base.push_back(joint);
    link = parent;
  }
  std::reverse(joints_tip_to_base.begin(), joints_tip_to_base.end());

  RobotModel model;
  auto chain = std::make_shared<Chain>();
  model.robot_name_ = urdf_model->getName();
  model.link_names_.push_back(base_link);
  for (const auto& joint : joints_tip_to_base) {
    chain->kdl.addSegment(toSegment(*joint, joint->child_link_name, source_name));
    model.link_names_.push_back(joint->child_link_name);
    if (joint->type == urdf::Joint::FIXED) {
      model.segment_joint_.push_back(-1);
      continue;
    }
    model.segment_joint_.push_back(static_cast<int>(model.joint_names_.size()));
    model.joint_names_.push_back(joint->name);
    JointLimits limits{-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                       std::numeric_limits<double>::infinity()};
    if (joint->limits) {
      if (joint->type != urdf::Joint::CONTINUOUS) {
        limits.position_lower = joint->limits->lower;
        limits.position_upper = joint->limits->upper;
        if (!(limits.position_lower <= limits.position_upper)) {
          throw ModelError(source_name + ": joint '" + joint->name + "' has lower limit above upper limit");
        }
      }
      if (joint->limits->velocity > 0.0) limits.velocity = joint->limits->velocity;
    } else if (joint->type != urdf::Joint::CONTINUOUS) {
      throw ModelError(source_name + ": joint '" + joint->name + "' has no <limit> element");
    }
    model.limits_.push_back(limits);
  }

  if (model.joint_names_.size() > static_cast<std::size_t>(kMaxJoints)) {
    throw ModelError(source_name + ": the chain '" + base_link + "' → '" + tip_link + "' has " +
                     std::to_string(model.joint_names_.size()) + " actuated joints; pivot supports at most " +
                     std::to_string(kMaxJoints));
  }
  model.chain_ = std::move(chain);
  const auto n = static_cast<Eigen::Index>(model.limits_.size());
  model.q_lower_.resize(n);
  model.q_upper_.resize(n);
  model.qd_max_.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const auto& lim = model.limits_[static_cast<std::size_t>(j)];
    model.q_lower_[j] = lim.position_lower;
    model.q_upper_[j] = lim.position_upper;
    model.qd_max_[j] = lim.velocity;
  }
  return model;
}

std::optional<LinkId> RobotModel::findLink(const std::string& link_name) const {
  const auto it = std::find(link_names_.begin(), link_names_.end(), link_name);
  if (it == link_names_.end()) return std::nullopt;
  return static_cast<LinkId>(it - link_names_.begin());
}

LinkId RobotModel::linkId(const std::string& link_name) const {
  if (const auto id = findLink(link_name)) return *id;
  throw ModelError("link '" + link_name + "' is not on the chain " + baseLink() + " → " + tipLink());
}

}  // namespace pivot::robot
