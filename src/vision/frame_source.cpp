#include <pivot/vision/frame_source.hpp>

#include <pivot/vision/calibration.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <opencv2/videoio/registry.hpp>

#include <cmath>
#include <filesystem>

namespace pivot::vision {

struct FrameSource::Impl {
  std::string path;
  double fps = 30.0;
  bool video = false;
  cv::VideoCapture capture;
  std::vector<std::string> files;
  std::size_t index = 0;
  cv::Size size;
  cv::Mat first;  // the first frame, read at open (checks the source and gives its size)
  bool first_pending = false;
  double first_time = 0.0;

  void open() {
    index = 0;
    if (video) {
      capture.release();
      // FFmpeg explicitly when OpenCV has it: with CAP_ANY an unreadable file falls through to GStreamer,
      // whose plugin scan leaks (libusb) and prints pipeline errors for what is simply a bad file.
      const int api = cv::videoio_registry::hasBackend(cv::CAP_FFMPEG) ? cv::CAP_FFMPEG : cv::CAP_ANY;
      if (!capture.open(path, api) || !capture.isOpened()) throw FrameSourceError("cannot open video '" + path + "'");
      const double reported = capture.get(cv::CAP_PROP_FPS);
      if (std::isfinite(reported) && reported > 0.0 && reported < 1000.0) fps = reported;
      if (!capture.read(first) || first.empty()) throw FrameSourceError("video '" + path + "' has no readable frame");
    } else {
      first = cv::imread(files.front(), cv::IMREAD_COLOR);
      if (first.empty()) throw FrameSourceError("cannot read image '" + files.front() + "'");
    }
    first_time = 0.0;
    size = first.size();
    first_pending = true;
  }
};

FrameSource::FrameSource(const std::string& path, double image_fps) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.path = path;
  if (!(image_fps > 0.0) || !std::isfinite(image_fps)) throw FrameSourceError("frame rate must be positive");
  s.fps = image_fps;
  namespace fs = std::filesystem;
  const bool glob = path.find_first_of("*?") != std::string::npos;
  std::error_code ec;
  if (glob || fs::is_directory(path, ec)) {
    try {
      s.files = listImages(path);
    } catch (const CalibrationError& e) {
      throw FrameSourceError(e.what());
    }
    if (s.files.empty()) throw FrameSourceError("no images in '" + path + "'");
  } else if (!fs::exists(path, ec)) {
    throw FrameSourceError("no such file or folder '" + path + "'");
  } else {
    s.video = true;
  }
  s.open();
}

FrameSource::~FrameSource() = default;
FrameSource::FrameSource(FrameSource&&) noexcept = default;
FrameSource& FrameSource::operator=(FrameSource&&) noexcept = default;

bool FrameSource::next(cv::Mat& frame, double& time_s) {
  Impl& s = *impl_;
  if (s.first_pending) {
    s.first_pending = false;
    frame = s.first;
    time_s = 0.0;
    s.index = 1;
    return true;
  }
  if (s.video) {
    if (!s.capture.read(frame) || frame.empty()) return false;
    time_s = static_cast<double>(s.index) / s.fps;
    ++s.index;
    return true;
  }
  if (s.index >= s.files.size()) return false;
  frame = cv::imread(s.files[s.index], cv::IMREAD_COLOR);
  if (frame.empty()) throw FrameSourceError("cannot read image '" + s.files[s.index] + "'");
  time_s = static_cast<double>(s.index) / s.fps;
  ++s.index;
  return true;
}

void FrameSource::rewind() { impl_->open(); }
bool FrameSource::isVideo() const { return impl_->video; }
double FrameSource::frameRate() const { return impl_->fps; }
cv::Size FrameSource::frameSize() const { return impl_->size; }
const std::string& FrameSource::path() const { return impl_->path; }

}  // namespace pivot::vision
