#include <pivot/dds/camera_backend.hpp>

#include "domain_impl.hpp"
#include "messages.hpp"

#include <opencv2/imgproc.hpp>

#include <condition_variable>
#include <cstring>
#include <mutex>
#include <optional>

namespace pivot::dds {
namespace {

using detail::QosProfile;

class Ros2Camera final : public DdsCamera {
 public:
  Ros2Camera(std::shared_ptr<Domain> domain, const std::string& image_topic, std::shared_ptr<const runtime::Clock> clock,
             const CameraBackendOptions& options)
      : domain_(std::move(domain)), clock_(std::move(clock)), image_topic_(image_topic), options_(options) {
    if (!clock_) throw std::invalid_argument("ros2 camera: no clock");
    const std::string info_topic =
        options.camera_info_topic.empty() ? cameraInfoTopicFor(image_topic) : options.camera_info_topic;
    Domain::Impl& transport = domain_->impl();
    std::lock_guard lock(transport.topics_mutex);
    info_reader_.emplace(transport.participant, &sensor_msgs_msg_dds__CameraInfo__desc, detail::rosTopic(info_topic),
                         QosProfile::kSensor, [this](const void* sample, const dds_sample_info_t&) {
                           onInfo(*static_cast<const detail::CameraInfoMsg*>(sample));
                         });
    image_reader_.emplace(transport.participant, &sensor_msgs_msg_dds__Image__desc, detail::rosTopic(image_topic),
                          QosProfile::kSensor, [this](const void* sample, const dds_sample_info_t&) {
                            onImage(*static_cast<const detail::ImageMsg*>(sample));
                          });
  }
  ~Ros2Camera() override {
    image_reader_.reset();
    info_reader_.reset();
  }

  std::string name() const override { return "ros2:" + image_topic_; }

  bool latestFrame(runtime::Frame& frame) override {
    std::lock_guard lock(mutex_);
    if (frame_.sequence == 0) return false;
    frame = frame_;
    return true;
  }

  vision::CameraModel cameraModel() const override {
    std::lock_guard lock(mutex_);
    return model_;
  }

  double frameRate() const override { return options_.frame_rate_hz; }

  CameraBackendStats stats() const override {
    std::lock_guard lock(mutex_);
    CameraBackendStats s = stats_;
    s.last_frame_age_s = frame_.sequence > 0 ? detail::steadySeconds() - last_frame_steady_s_ : -1.0;
    return s;
  }

  bool waitForFirstFrame(double timeout_s) override {
    std::unique_lock lock(mutex_);
    return first_frame_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return frame_.sequence > 0; });
  }

  void setFrameObserver(std::function<void(double, double)> observer) override {
    std::lock_guard lock(mutex_);
    observer_ = std::move(observer);
  }

 private:
  void refuse(std::uint64_t CameraBackendStats::*counter, std::string reason) {
    std::lock_guard lock(mutex_);
    ++(stats_.*counter);
    ++stats_.frames_refused;
    stats_.last_refusal = std::move(reason);
  }

  void onInfo(const detail::CameraInfoMsg& msg) {
    const std::string model_name = msg.distortion_model == nullptr ? "" : msg.distortion_model;
    std::string problem;
    Eigen::Matrix3d K;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) K(r, c) = msg.k[3 * r + c];
    vision::Vector5d D = vision::Vector5d::Zero();
    if (model_name != "plumb_bob" && !(model_name.empty() && msg.d._length == 0)) {
      problem = "camera_info distortion model '" + model_name + "' (only plumb_bob)";
    } else if (msg.d._length != 0 && msg.d._length != 5) {
      problem = "camera_info with " + std::to_string(msg.d._length) + " plumb_bob coefficients (5 expected)";
    } else {
      for (std::uint32_t i = 0; i < msg.d._length; ++i) D[i] = msg.d._buffer[i];
    }
    if (problem.empty() && (msg.width == 0 || msg.height == 0 || !K.allFinite() || !D.allFinite() || K(0, 0) <= 0.0 ||
                            K(1, 1) <= 0.0)) {
      problem = "camera_info with a zero size or an invalid K";
    }
    std::lock_guard lock(mutex_);
    if (!problem.empty()) {
      ++stats_.camera_infos_refused;
      stats_.last_refusal = problem;
      return;
    }
    if (have_info_ && model_.width == static_cast<int>(msg.width) && model_.height == static_cast<int>(msg.height) &&
        model_.K == K && model_.D == D) {
      return;  // the usual case: the same calibration with every frame
    }
    model_ = vision::makeCameraModel(K, D, cv::Size(static_cast<int>(msg.width), static_cast<int>(msg.height)));
    have_info_ = true;
  }

  void onImage(const detail::ImageMsg& msg) {
    const double arrival = detail::systemSeconds();
    int width = 0, height = 0;
    {
      std::lock_guard lock(mutex_);
      if (!have_info_) {
        ++stats_.frames_before_info;
        return;
      }
      width = model_.width;
      height = model_.height;
    }
    const std::string encoding = msg.encoding == nullptr ? "" : msg.encoding;
    int channels = 0;
    if (encoding == "rgb8" || encoding == "bgr8") channels = 3;
    if (encoding == "mono8") channels = 1;
    if (channels == 0) {
      refuse(&CameraBackendStats::refused_encoding, "image encoding '" + encoding + "' (rgb8, bgr8, mono8 only)");
      return;
    }
    if (static_cast<int>(msg.width) != width || static_cast<int>(msg.height) != height) {
      refuse(&CameraBackendStats::refused_size, "image " + std::to_string(msg.width) + "×" + std::to_string(msg.height) +
                                                    " but camera_info " + std::to_string(width) + "×" +
                                                    std::to_string(height));
      return;
    }
    const std::size_t row = static_cast<std::size_t>(msg.width) * static_cast<std::size_t>(channels);
    if (msg.step < row || static_cast<std::size_t>(msg.data._length) < static_cast<std::size_t>(msg.step) * msg.height) {
      refuse(&CameraBackendStats::refused_size, "image data of " + std::to_string(msg.data._length) +
                                                    " bytes for step " + std::to_string(msg.step) + " × height " +
                                                    std::to_string(msg.height));
      return;
    }
    const cv::Mat view(height, width, channels == 3 ? CV_8UC3 : CV_8UC1, const_cast<std::uint8_t*>(msg.data._buffer),
                       msg.step);
    cv::Mat bgr;
    if (encoding == "bgr8") {
      bgr = view.clone();
    } else if (encoding == "rgb8") {
      cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
    } else {
      cv::cvtColor(view, bgr, cv::COLOR_GRAY2BGR);
    }
    std::function<void(double, double)> observer;
    {
      std::lock_guard lock(mutex_);
      frame_.image = bgr;
      // Capture time on the runtime's clock: the header stamp (system time, ROS's convention) taken
      // back by its age; a stamp from another time base (age < 0 or ≥ 5 s) counts as captured now.
      const double age = arrival - detail::seconds(msg.header.stamp);
      frame_.time_s = clock_->now() - (age >= 0.0 && age < 5.0 ? age : 0.0);
      frame_.sequence += 1;
      ++stats_.frames_received;
      last_frame_steady_s_ = detail::steadySeconds();
      observer = observer_;
      if (frame_.sequence == 1) first_frame_.notify_all();
    }
    if (observer) observer(detail::seconds(msg.header.stamp), arrival);
  }

  std::shared_ptr<Domain> domain_;
  std::shared_ptr<const runtime::Clock> clock_;
  std::string image_topic_;
  CameraBackendOptions options_;

  mutable std::mutex mutex_;
  std::condition_variable first_frame_;
  bool have_info_ = false;
  vision::CameraModel model_;
  runtime::Frame frame_;
  double last_frame_steady_s_ = 0.0;
  CameraBackendStats stats_;
  std::function<void(double, double)> observer_;

  std::optional<detail::Reader> info_reader_;
  std::optional<detail::Reader> image_reader_;
};

}  // namespace

std::string cameraInfoTopicFor(const std::string& image_topic) {
  const std::size_t slash = image_topic.rfind('/');
  if (slash == std::string::npos) return "camera_info";
  return image_topic.substr(0, slash + 1) + "camera_info";
}

std::unique_ptr<DdsCamera> makeRos2Camera(std::shared_ptr<Domain> domain, const std::string& image_topic,
                                          std::shared_ptr<const runtime::Clock> clock,
                                          const CameraBackendOptions& options) {
  return std::make_unique<Ros2Camera>(std::move(domain), image_topic, std::move(clock), options);
}

}  // namespace pivot::dds
