#pragma once
// Private to the robot layer (and its tests and benchmarks): the KDL chain behind a RobotModel. Public
// headers expose no KDL type; this header is not installed.

#include <pivot/robot/robot_model.hpp>

#include <kdl/chain.hpp>

namespace pivot::robot {

struct RobotModel::Chain {
  KDL::Chain kdl;  // one segment per URDF joint from base to tip, fixed joints included
};

namespace detail {
struct ModelAccess {
  static const KDL::Chain& kdlChain(const RobotModel& model) { return model.chain_->kdl; }
};
}  // namespace detail

/// The KDL chain of @p model (one segment per URDF joint from base to tip, fixed joints included).
inline const KDL::Chain& kdlChain(const RobotModel& model) { return detail::ModelAccess::kdlChain(model); }

}  // namespace pivot::robot
