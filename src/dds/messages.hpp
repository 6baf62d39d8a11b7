#pragma once
// Internal: the idlc-generated C types (ROS 2 names) and small helpers between them and pivot's types.
#include "builtin_interfaces.h"
#include "lbr_fri_idl.h"
#include "pivot_msgs.h"
#include "sensor_msgs.h"
#include "std_msgs.h"

#include <chrono>
#include <cmath>
#include <cstdint>

namespace pivot::dds::detail {

using TimeMsg = builtin_interfaces_msg_dds__Time_;
using HeaderMsg = std_msgs_msg_dds__Header_;
using LbrStateMsg = lbr_fri_idl_msg_dds__LBRState_;
using LbrCommandMsg = lbr_fri_idl_msg_dds__LBRJointPositionCommand_;
using JointStateMsg = sensor_msgs_msg_dds__JointState_;
using ImageMsg = sensor_msgs_msg_dds__Image_;
using CameraInfoMsg = sensor_msgs_msg_dds__CameraInfo_;
using Float64MultiArrayMsg = std_msgs_msg_dds__Float64MultiArray_;
using StringMsg = std_msgs_msg_dds__String_;
using Int32Msg = std_msgs_msg_dds__Int32_;
using EmptyMsg = std_msgs_msg_dds__Empty_;
using ServoStatusMsg = pivot_msgs_msg_dds__ServoStatus_;
using GroundTruthMsg = pivot_msgs_msg_dds__SimGroundTruth_;
using VentilatorCycleMsg = pivot_msgs_msg_dds__VentilatorCycle_;

inline constexpr int kLbrJoints = 7;

inline double seconds(const TimeMsg& t) { return static_cast<double>(t.sec) + 1e-9 * static_cast<double>(t.nanosec); }

inline TimeMsg toTimeMsg(double seconds_since_epoch) {
  const double whole = std::floor(seconds_since_epoch);
  TimeMsg t{};
  t.sec = static_cast<std::int32_t>(whole);
  t.nanosec = static_cast<std::uint32_t>(std::lround((seconds_since_epoch - whole) * 1e9) % 1000000000L);
  return t;
}

/// System time (ROS time on a machine without simulated time).
inline double systemSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// Steady seconds (for ages and latencies).
inline double steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace pivot::dds::detail
