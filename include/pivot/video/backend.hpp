#pragma once
/// @file
/// Camera backends on OpenCV's VideoCapture, for running the runtime and the GUI on a recording or a
/// capture card:
///   - `video:FILE`  any file OpenCV reads (or an image folder / glob), delivered at its frame rate on the
///                   wall clock (a frame becomes the newest when its time has come; frames are never early);
///   - `v4l2:DEV`    a V4L2 device (`/dev/videoN`, or N) through cv::CAP_V4L2, newest frame as it arrives.
/// Both need the calibration of the frames: BackendRequest::options["camera_info"] = a camera_info YAML.
/// Options: "loop" = "1" replays a recording from the start at its end (default: the last frame stays).
/// A reader thread decodes; latestFrame only copies a cv::Mat header under a mutex (no I/O, no allocation).
///
/// Usage:
///   runtime::BackendFactory factory;  video::registerBackends(factory);
///   request.camera = "video:run.mp4";  request.options["camera_info"] = "scope.yaml";
///   runtime::Backends b = factory.make(request);

#include <pivot/runtime/backend_factory.hpp>
#include <pivot/runtime/ports.hpp>

#include <memory>
#include <string>

namespace pivot::video {

/// Adds the "video" and "v4l2" camera schemes.
void registerBackends(runtime::BackendFactory& factory);

/// A recording as a camera port (what `video:FILE` builds). @throws runtime::BackendError
std::shared_ptr<runtime::CameraPort> makeVideoCamera(const std::string& path, const vision::CameraModel& camera,
                                                     bool loop = false);
/// A V4L2 device as a camera port (what `v4l2:DEV` builds). @throws runtime::BackendError
std::shared_ptr<runtime::CameraPort> makeV4l2Camera(const std::string& device, const vision::CameraModel& camera);

}  // namespace pivot::video
