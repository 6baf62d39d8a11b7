#pragma once
/// @file
/// The DDS backends by name, for runtime::BackendFactory:
///   robot  lbr[:NS]           lbr_fri_ros2_stack (NS default "lbr")
///   robot  ros2-control[:NS]  ros2_control's joint_states + forward_position_controller (NS default "")
///   camera ros2[:TOPIC]       sensor_msgs/Image + CameraInfo (TOPIC default /endoscope/image_raw)
/// Request options: "domain" (DDS domain id; default ROS_DOMAIN_ID or 0), "wait_s" (start-up: how long
/// to wait for the first joint state / frame, default 10), "period" (ros2-control's period, s, default
/// 0.01). Building a backend waits for its first sample and fails with a clear message otherwise.
///
/// Usage:
///   runtime::BackendFactory factory;  dds::registerBackends(factory);
///   auto b = factory.make({.robot = "lbr", .camera = "ros2:/endoscope/image_raw", .model = &model});

#include <pivot/dds/domain.hpp>
#include <pivot/dds/sim_process.hpp>
#include <pivot/runtime/backend_factory.hpp>

#include <memory>

namespace pivot::dds {

void registerBackends(runtime::BackendFactory& factory);

/// The process's Domain for @p domain_id, shared by every backend that asks (made on first use).
std::shared_ptr<Domain> sharedDomain(int domain_id);

/// The domain id of @p request ("domain" option, else ROS_DOMAIN_ID, else 0). @throws BackendError
int domainOf(const runtime::BackendRequest& request);

/// `pivot sim-serve` in a child process and the ports that reach it only through DDS: lbr robot, ros2
/// camera, a wall clock, and a WorldPort over DDS (ground truth from rt/pivot/sim/ground_truth, scene
/// controls and limit counts through rt/pivot/sim/act). The child lives as long as the returned ports.
/// This is the hook of `pivot scenario NAME --dds` (scenario::Options::make_backends).
/// @throws BackendError when the simulator does not come up within @p options' wait.
runtime::Backends makeSimServeBackends(const runtime::BackendRequest& request, SimServeOptions options,
                                       double wait_s = 60.0);

}  // namespace pivot::dds
