#pragma once
/// @file
/// Camera backend ros2[:TOPIC] (runtime::CameraPort): sensor_msgs/Image on rt/TOPIC (default
/// /endoscope/image_raw) with its sensor_msgs/CameraInfo on the sibling topic camera_info
/// (/endoscope/camera_info). Encodings rgb8, bgr8, mono8 (delivered as BGR 8 bit); K and D (plumb_bob)
/// from CameraInfo. A frame whose size disagrees with its camera_info, an unknown encoding or
/// inconsistent data length is refused and counted (stats(), with the reason). Frames are ignored
/// until the first camera_info has arrived. Frame::time_s is the capture time (header stamp, system time)
/// on the runtime's clock when the stamp is recent, else the arrival time.

#include <pivot/dds/domain.hpp>
#include <pivot/runtime/ports.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace pivot::dds {

struct CameraBackendStats {
  std::uint64_t frames_received = 0;
  std::uint64_t frames_refused = 0;
  std::uint64_t refused_size = 0;       ///< size differs from camera_info's, or data shorter than step × height
  std::uint64_t refused_encoding = 0;
  std::uint64_t frames_before_info = 0; ///< ignored: no camera_info yet
  std::uint64_t camera_infos_refused = 0;
  std::string last_refusal;
  double last_frame_age_s = -1.0;       ///< wall time since the newest accepted frame, −1 before the first
};

struct CameraBackendOptions {
  /// ROS name of the camera_info topic; empty: the image topic's sibling "camera_info".
  std::string camera_info_topic;
  double frame_rate_hz = 30.0;  ///< nominal rate (watchdog defaults)
};

class DdsCamera : public runtime::CameraPort {
 public:
  virtual CameraBackendStats stats() const = 0;
  /// Blocks until the first accepted frame, at most @p timeout_s. @return false on time-out.
  virtual bool waitForFirstFrame(double timeout_s) = 0;
  /// Called on the receive thread for every accepted frame with its header stamp and its arrival time,
  /// both system time (s): for latency measurements.
  virtual void setFrameObserver(std::function<void(double stamp_s, double arrival_s)> observer) = 0;
};

/// The camera_info topic next to @p image_topic ("/endoscope/image_raw" → "/endoscope/camera_info").
std::string cameraInfoTopicFor(const std::string& image_topic);

/// @param image_topic ROS name, e.g. "/endoscope/image_raw"
/// @throws DdsError
std::unique_ptr<DdsCamera> makeRos2Camera(std::shared_ptr<Domain> domain, const std::string& image_topic,
                                          std::shared_ptr<const runtime::Clock> clock,
                                          const CameraBackendOptions& options = {});

}  // namespace pivot::dds
