#include <pivot/video/backend.hpp>

#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/frame_source.hpp>

#include <opencv2/videoio.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace pivot::video {
namespace {

/// The newest frame, shared between the reader thread and latestFrame.
class FrameMailbox {
 public:
  void put(const cv::Mat& image, double time_s) {
    std::lock_guard lock(mutex_);
    image_ = image;
    time_s_ = time_s;
    ++sequence_;
  }
  bool get(runtime::Frame& frame) {
    std::lock_guard lock(mutex_);
    if (sequence_ == 0) return false;
    frame.image = image_;  // shares the pixels: no allocation
    frame.time_s = time_s_;
    frame.sequence = sequence_;
    return true;
  }

 private:
  std::mutex mutex_;
  cv::Mat image_;
  double time_s_ = 0.0;
  std::uint64_t sequence_ = 0;
};

double wallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

class CameraBase : public runtime::CameraPort {
 public:
  ~CameraBase() override { stopReader(); }
  bool latestFrame(runtime::Frame& frame) override { return mailbox_.get(frame); }
  vision::CameraModel cameraModel() const override { return camera_; }

 protected:
  void stopReader() {
    {
      std::lock_guard lock(stop_mutex_);
      stop_ = true;
    }
    stop_cv_.notify_all();
    if (reader_.joinable()) reader_.join();
  }
  /// Sleeps until @p wall_time (steady clock seconds) or stop; true when stopped.
  bool waitUntil(double wall_time) {
    std::unique_lock lock(stop_mutex_);
    const auto deadline = std::chrono::steady_clock::time_point(
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(wall_time)));
    return stop_cv_.wait_until(lock, deadline, [this] { return stop_; });
  }
  bool stopped() {
    std::lock_guard lock(stop_mutex_);
    return stop_;
  }

  vision::CameraModel camera_;
  FrameMailbox mailbox_;
  std::thread reader_;
  std::mutex stop_mutex_;
  std::condition_variable stop_cv_;
  bool stop_ = false;
  // The runtime's wall clock starts at construction of the backends; frame times are seconds since the
  // camera started, on the same steady clock the runtime's WallClock uses.
  double origin_ = wallSeconds();
};

class VideoCamera final : public CameraBase {
 public:
  VideoCamera(const std::string& path, const vision::CameraModel& camera, bool loop)
      : source_(path, 30.0), name_("video:" + path), loop_(loop) {
    camera_ = camera;
    if (source_.frameSize() != camera.size()) {
      throw runtime::BackendError(name_ + ": frames are " + std::to_string(source_.frameSize().width) + "x" +
                                  std::to_string(source_.frameSize().height) + ", the calibration is " +
                                  std::to_string(camera.width) + "x" + std::to_string(camera.height));
    }
    reader_ = std::thread([this] { run(); });
  }
  ~VideoCamera() override { stopReader(); }
  std::string name() const override { return name_; }
  double frameRate() const override { return source_.frameRate(); }

 private:
  void run() {
    double offset = 0.0;  // recording time of the loop start
    cv::Mat frame;
    double t = 0.0, last_t = 0.0;
    while (!stopped()) {
      bool have = false;
      try {
        have = source_.next(frame, t);
        if (!have && loop_) {
          offset += last_t + 1.0 / source_.frameRate();
          source_.rewind();
          have = source_.next(frame, t);
        }
      } catch (const vision::FrameSourceError&) {
        have = false;  // an unreadable frame ends the recording; the last frame stays the newest
      }
      if (!have) return;
      last_t = t;
      // paced on the wall clock at the recording's frame rate: a frame is never delivered early
      if (waitUntil(origin_ + offset + t)) return;
      mailbox_.put(frame.clone(), offset + t);
    }
  }
  vision::FrameSource source_;
  std::string name_;
  bool loop_;
};

class V4l2Camera final : public CameraBase {
 public:
  V4l2Camera(const std::string& device, const vision::CameraModel& camera) : name_("v4l2:" + device) {
    camera_ = camera;
    bool opened = false;
    char* end = nullptr;
    const long index = std::strtol(device.c_str(), &end, 10);
    if (end && *end == '\0' && !device.empty()) {
      opened = capture_.open(static_cast<int>(index), cv::CAP_V4L2);
    } else {
      opened = capture_.open(device, cv::CAP_V4L2);
    }
    if (!opened || !capture_.isOpened()) throw runtime::BackendError(name_ + ": cannot open the V4L2 device");
    capture_.set(cv::CAP_PROP_FRAME_WIDTH, camera.width);
    capture_.set(cv::CAP_PROP_FRAME_HEIGHT, camera.height);
    const int w = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH));
    const int h = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT));
    if (w != camera.width || h != camera.height) {
      throw runtime::BackendError(name_ + ": the device delivers " + std::to_string(w) + "x" + std::to_string(h) +
                                  ", the calibration is " + std::to_string(camera.width) + "x" +
                                  std::to_string(camera.height));
    }
    const double fps = capture_.get(cv::CAP_PROP_FPS);
    fps_ = std::isfinite(fps) && fps > 0.0 ? fps : 30.0;
    reader_ = std::thread([this] { run(); });
  }
  ~V4l2Camera() override { stopReader(); }
  std::string name() const override { return name_; }
  double frameRate() const override { return fps_; }

 private:
  void run() {
    cv::Mat frame;
    while (!stopped()) {
      if (!capture_.read(frame) || frame.empty()) {
        if (waitUntil(wallSeconds() + 0.01)) return;  // no frame: the runtime's camera watchdog reports it
        continue;
      }
      mailbox_.put(frame.clone(), wallSeconds() - origin_);
    }
  }
  cv::VideoCapture capture_;
  std::string name_;
  double fps_ = 30.0;
};

vision::CameraModel calibrationFrom(const runtime::BackendRequest& request, const std::string& who) {
  const auto it = request.options.find("camera_info");
  if (it == request.options.end() || it->second.empty()) {
    throw runtime::BackendError(who + ": needs the calibration of its frames (option camera_info=YAML)");
  }
  try {
    return vision::loadCameraInfo(it->second);
  } catch (const vision::CameraInfoError& e) {
    throw runtime::BackendError(who + ": " + e.what());
  }
}

}  // namespace

std::shared_ptr<runtime::CameraPort> makeVideoCamera(const std::string& path, const vision::CameraModel& camera,
                                                     bool loop) {
  if (path.empty()) throw runtime::BackendError("video: needs a file (video:FILE)");
  try {
    return std::make_shared<VideoCamera>(path, camera, loop);
  } catch (const vision::FrameSourceError& e) {
    throw runtime::BackendError("video:" + path + ": " + e.what());
  }
}

std::shared_ptr<runtime::CameraPort> makeV4l2Camera(const std::string& device, const vision::CameraModel& camera) {
  if (device.empty()) throw runtime::BackendError("v4l2: needs a device (v4l2:/dev/videoN)");
  return std::make_shared<V4l2Camera>(device, camera);
}

void registerBackends(runtime::BackendFactory& factory) {
  factory.addCamera(
      "video",
      [](const std::string& argument, const runtime::BackendRequest& request, runtime::Backends& b) {
        const auto loop = request.options.find("loop");
        b.camera = makeVideoCamera(argument, calibrationFrom(request, "video:" + argument),
                                   loop != request.options.end() && loop->second == "1");
      },
      "a recording (any file OpenCV reads, a folder or a glob) at its frame rate; option camera_info=YAML");
  factory.addCamera(
      "v4l2",
      [](const std::string& argument, const runtime::BackendRequest& request, runtime::Backends& b) {
        b.camera = makeV4l2Camera(argument, calibrationFrom(request, "v4l2:" + argument));
      },
      "a V4L2 capture device (v4l2:/dev/videoN); option camera_info=YAML");
}

}  // namespace pivot::video
