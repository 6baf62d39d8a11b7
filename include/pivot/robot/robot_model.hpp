#pragma once
/// @file
/// The immutable robot description: the kinematic chain from a base link to a tip link of a URDF,
/// with joint names and limits. Built once (it may allocate and throw); used read-only by the
/// allocation-free kinematics in kinematics.hpp. Any serial arm with up to kMaxJoints actuated joints.

#include <pivot/robot/joint_vector.hpp>

#include <Eigen/Core>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::robot {

/// Thrown when a robot description cannot be built: missing file, malformed XML, unknown link,
/// a chain that does not connect, an unsupported joint type. The message says which.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Limits of one actuated joint, SI units (rad or m, rad/s or m/s).
struct JointLimits {
  double position_lower;
  double position_upper;
  double velocity;
};

/// Index of a link on the chain: 0 is the base link, k the child link of the k-th URDF joint
/// (fixed joints included) walking from base to tip.
using LinkId = int;

namespace detail {
struct ModelAccess;  // src/robot: the kinematic chain behind the model (not part of the public API)
}

class RobotModel {
 public:
  /// Parses the URDF file at @p urdf_path and extracts the chain @p base_link → @p tip_link.
  /// @throws ModelError on any failure, with a message naming the file, link or joint at fault; also when the
  ///         chain has more than kMaxJoints actuated joints.
  static RobotModel fromUrdfFile(const std::string& urdf_path, const std::string& base_link,
                                 const std::string& tip_link);
  /// As fromUrdfFile, from XML text; @p source_name is used in error messages.
  static RobotModel fromUrdfString(const std::string& urdf_xml, const std::string& base_link,
                                   const std::string& tip_link,
                                   const std::string& source_name = "<string>");

  /// Number of actuated joints (revolute, continuous or prismatic) on the chain, ≤ kMaxJoints.
  int nq() const { return static_cast<int>(joint_names_.size()); }
  /// Number of links on the chain, base included.
  int numLinks() const { return static_cast<int>(link_names_.size()); }

  const std::string& robotName() const { return robot_name_; }
  const std::string& baseLink() const { return link_names_.front(); }
  const std::string& tipLink() const { return link_names_.back(); }
  const std::vector<std::string>& jointNames() const { return joint_names_; }
  const std::vector<std::string>& linkNames() const { return link_names_; }
  const std::vector<JointLimits>& jointLimits() const { return limits_; }

  /// Position limits and velocity limits as vectors of size nq (rad, rad/s).
  const JointVector& positionLower() const { return q_lower_; }
  const JointVector& positionUpper() const { return q_upper_; }
  const JointVector& velocityLimit() const { return qd_max_; }

  /// The link's id on the chain, or nullopt when the chain does not contain it.
  std::optional<LinkId> findLink(const std::string& link_name) const;
  /// The link's id on the chain. @throws ModelError when the chain does not contain it.
  LinkId linkId(const std::string& link_name) const;

  /// For each chain segment (one per URDF joint from base to tip, fixed joints included), the index of its
  /// actuated joint in q, or -1 for a fixed joint.
  const std::vector<int>& segmentJointIndex() const { return segment_joint_; }

 private:
  RobotModel() = default;
  friend struct detail::ModelAccess;
  struct Chain;  // defined in src/robot (the kinematic chain; immutable, shared between copies)

  std::string robot_name_;
  std::shared_ptr<const Chain> chain_;
  std::vector<std::string> link_names_;
  std::vector<std::string> joint_names_;
  std::vector<JointLimits> limits_;
  std::vector<int> segment_joint_;
  JointVector q_lower_, q_upper_, qd_max_;
};

}  // namespace pivot::robot
