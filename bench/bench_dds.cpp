// DDS transport on loopback, between two processes (the peer runs in a forked child):
//  - DdsStateToCommand: an lbr_fri_ros2_stack-like arm publishes LBRState; pivot's lbr backend answers
//    each state with a guarded command. Reported: the arm's round trip state out → command in (p50,
//    p99, max), which bounds pivot's state in → command out (goal p99 ≤ 1 ms).
//  - DdsImages: 480×480 rgb8 images with camera_info at 30 Hz into the ros2 camera backend. Reported:
//    frames lost per 1000 (goal ≤ 1) and the image latency publish → delivered as BGR (p50, p99).
// Environment: PIVOT_BENCH_DDS_SECONDS (image run length, default 60), PIVOT_BENCH_DDS_STATES (default
// 5000); CYCLONEDDS_URI defaults to the loopback configuration of the tests.
#include <pivot/dds/camera_backend.hpp>
#include <pivot/dds/peers.hpp>
#include <pivot/dds/robot_backends.hpp>
#include <pivot/robot/endoscope.hpp>

#include <benchmark/benchmark.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace pivot;

constexpr int kDomain = 231;

double envNumber(const char* name, double fallback) {
  const char* text = std::getenv(name);
  return text != nullptr && *text != '\0' ? std::atof(text) : fallback;
}

double systemSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const auto index = static_cast<std::size_t>(p * static_cast<double>(values.size() - 1));
  return values[index];
}

class SteadyClock final : public runtime::Clock {
 public:
  double now() const override {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }
  void sleepUntil(double) override {}
  bool simulated() const override { return false; }
};

/// Runs @p child in a forked process (before this process made any DDS entity there); returns its pid.
/// The child writes its results as doubles into the pipe @p fd.
template <class F>
pid_t forkPeer(int fds[2], F child) {
  if (pipe(fds) != 0) std::abort();
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    const std::vector<double> results = child();
    const ssize_t n = write(fds[1], results.data(), results.size() * sizeof(double));
    (void)n;
    close(fds[1]);
    _exit(0);
  }
  close(fds[1]);
  return pid;
}

std::vector<double> readResults(int fd, std::size_t count) {
  std::vector<double> values(count, 0.0);
  std::size_t got = 0;
  auto* bytes = reinterpret_cast<char*>(values.data());
  while (got < count * sizeof(double)) {
    const ssize_t n = read(fd, bytes + got, count * sizeof(double) - got);
    if (n <= 0) break;
    got += static_cast<std::size_t>(n);
  }
  close(fd);
  return values;
}

void DdsStateToCommand(benchmark::State& state) {
  const int n_states = static_cast<int>(envNumber("PIVOT_BENCH_DDS_STATES", 5000));
  for (auto _ : state) {
    int fds[2];
    const pid_t pid = forkPeer(fds, [n_states] {
      auto domain = std::make_shared<dds::Domain>(kDomain);
      dds::LbrArmPeer arm(domain, "bench_lbr");
      std::mutex mutex;
      std::condition_variable answered;
      std::uint64_t commands = 0;
      arm.setCommandCallback([&](const std::array<double, 7>&) {
        std::lock_guard lock(mutex);
        ++commands;
        answered.notify_all();
      });
      while (arm.matchedPeers() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      const Eigen::VectorXd q = robot::authorsStartConfiguration();
      dds::LbrStateSample sample;
      for (int j = 0; j < 7; ++j) sample.measured_joint_position[j] = q[j];
      std::vector<double> rtt;
      int lost = 0;
      for (int k = 0; k < n_states + 100; ++k) {
        sample.stamp_s = 1000.0 + 0.005 * k;
        std::unique_lock lock(mutex);
        const std::uint64_t before = commands;
        lock.unlock();
        const auto t0 = std::chrono::steady_clock::now();
        arm.publishState(sample);
        lock.lock();
        const bool ok = answered.wait_for(lock, std::chrono::milliseconds(100), [&] { return commands > before; });
        const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        lock.unlock();
        if (!ok) ++lost;
        if (k >= 100 && ok) rtt.push_back(dt);  // the first 100: warm-up
        std::this_thread::sleep_until(t0 + std::chrono::microseconds(5000));  // the FRI period
      }
      return std::vector<double>{percentile(rtt, 0.5), percentile(rtt, 0.99), percentile(rtt, 1.0),
                                 static_cast<double>(lost), static_cast<double>(rtt.size())};
    });
    {
      auto domain = std::make_shared<dds::Domain>(kDomain);
      const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::endoscopeByName("tilt"));
      auto robot = dds::makeLbrRobot(domain, model, std::make_shared<SteadyClock>(), {.ns = "bench_lbr"});
      runtime::JointState joint;
      std::uint64_t sequence = 0;
      int exited = 0;
      while (waitpid(pid, &exited, WNOHANG) == 0) {
        if (!robot->waitForNewState(sequence, 0.05)) continue;
        robot->latestJointState(joint);
        sequence = joint.sequence;
        robot->commandJointPositions(joint.position);
      }
    }
    const std::vector<double> r = readResults(fds[0], 5);
    state.counters["rtt_p50_us"] = r[0] * 1e6;
    state.counters["rtt_p99_us"] = r[1] * 1e6;
    state.counters["rtt_max_us"] = r[2] * 1e6;
    state.counters["unanswered"] = r[3];
    state.counters["states"] = r[4];
  }
}
BENCHMARK(DdsStateToCommand)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

void DdsImages(benchmark::State& state) {
  const double seconds = envNumber("PIVOT_BENCH_DDS_SECONDS", 60.0);
  const std::string topic = "/bench/image_raw";
  for (auto _ : state) {
    int fds[2];
    const pid_t pid = forkPeer(fds, [&] {
      auto domain = std::make_shared<dds::Domain>(kDomain);
      dds::ImagePublisher publisher(domain, topic);
      while (publisher.matchedReaders() < 1) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      std::this_thread::sleep_for(std::chrono::milliseconds(200));  // both readers matched
      Eigen::Matrix3d K;
      K << 420, 0, 240, 0, 420, 240, 0, 0, 1;
      const vision::CameraModel camera = vision::makeCameraModel(K, vision::Vector5d::Zero(), cv::Size(480, 480));
      cv::Mat image(480, 480, CV_8UC3);
      cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
      const int frames = static_cast<int>(seconds * 30.0);
      const auto start = std::chrono::steady_clock::now();
      for (int k = 0; k < frames; ++k) {
        image.at<cv::Vec3b>(0, 0) = cv::Vec3b(static_cast<std::uint8_t>(k), 0, 0);
        const double stamp = systemSeconds();
        publisher.publishCameraInfo(camera, stamp);
        publisher.publish(image, "rgb8", stamp);
        std::this_thread::sleep_until(start + std::chrono::microseconds(33333) * (k + 1));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      return std::vector<double>{static_cast<double>(frames)};
    });
    std::vector<double> latency;
    {
      auto domain = std::make_shared<dds::Domain>(kDomain);
      auto camera = dds::makeRos2Camera(domain, topic, std::make_shared<SteadyClock>());
      std::mutex mutex;
      latency.reserve(static_cast<std::size_t>(seconds * 30.0) + 10);
      camera->setFrameObserver([&](double stamp, double arrival) {
        const double delivered = systemSeconds();
        (void)arrival;
        std::lock_guard lock(mutex);
        latency.push_back(delivered - stamp);
      });
      int status = 0;
      waitpid(pid, &status, 0);
      camera->setFrameObserver({});
      state.counters["refused"] = static_cast<double>(camera->stats().frames_refused);
      state.counters["before_info"] = static_cast<double>(camera->stats().frames_before_info);
    }
    const double published = readResults(fds[0], 1)[0];
    const double received = static_cast<double>(latency.size());
    state.counters["published"] = published;
    state.counters["received"] = received;
    state.counters["lost_per_1000"] = published > 0 ? 1000.0 * (published - received) / published : 0.0;
    state.counters["latency_p50_ms"] = percentile(latency, 0.5) * 1e3;
    state.counters["latency_p99_ms"] = percentile(latency, 0.99) * 1e3;
    state.counters["latency_max_ms"] = percentile(latency, 1.0) * 1e3;
  }
}
BENCHMARK(DdsImages)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  setenv("CYCLONEDDS_URI", "file://" PIVOT_BENCH_DDS_LOOPBACK_CONFIG, 0);  // loopback unless set
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
