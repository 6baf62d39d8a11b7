#pragma once
/// @file
/// A DDS domain membership (one Cyclone DDS participant) shared by every pivot endpoint of a process:
/// the robot, camera and status backends and the simulator's server side.
///
/// The domain id is ROS 2's: ROS_DOMAIN_ID (default 0). The network configuration is Cyclone DDS's own,
/// from CYCLONEDDS_URI (tests and CI use a loopback-only configuration, test/dds/cyclonedds-loopback.xml).
///
/// Usage:
///   auto domain = std::make_shared<pivot::dds::Domain>();      // ROS_DOMAIN_ID or 0; throws DdsError

#include <memory>
#include <stdexcept>
#include <string>

namespace pivot::dds {

/// A DDS entity cannot be made or used (bad domain id, bad configuration, a failed write).
class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// ROS_DOMAIN_ID as an integer 0…232, 0 when unset. @throws DdsError when set but not a valid id.
int domainIdFromEnvironment();

class Domain {
 public:
  /// Joins domain @p domain_id. @throws DdsError
  explicit Domain(int domain_id = domainIdFromEnvironment());
  ~Domain();
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;
  int id() const;

  struct Impl;
  /// Internal (the layer's endpoints).
  Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::dds
