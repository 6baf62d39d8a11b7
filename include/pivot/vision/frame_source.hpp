#pragma once
/// @file
/// Frames of a recording: a video file (anything OpenCV's VideoCapture reads), an image folder or a glob,
/// in order, with their times. For `pivot track` and the `video:` camera backend.
///
/// Usage:
///   pivot::vision::FrameSource source("run.mp4");        // throws FrameSourceError with the reason
///   cv::Mat frame;  double t = 0.0;
///   while (source.next(frame, t)) use(frame, t);         // t: video position (s), or index / fps for images

#include <opencv2/core.hpp>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::vision {

struct FrameSourceError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class FrameSource {
 public:
  /// @param path a video file, a folder of images or a glob (`*`, `?` in the file name)
  /// @param image_fps frame rate given to image sequences (and to videos that report none)
  /// @throws FrameSourceError: no such file, nothing matches, the video cannot be opened or has no frame
  explicit FrameSource(const std::string& path, double image_fps = 30.0);
  ~FrameSource();
  FrameSource(FrameSource&&) noexcept;
  FrameSource& operator=(FrameSource&&) noexcept;

  /// The next frame (BGR) and its time (s). false at the end. An unreadable image in a sequence
  /// throws FrameSourceError naming it.
  bool next(cv::Mat& frame, double& time_s);
  /// Back to the first frame (videos: reopened). @throws FrameSourceError
  void rewind();
  bool isVideo() const;
  double frameRate() const;   ///< Hz
  cv::Size frameSize() const; ///< of the first frame
  const std::string& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::vision
