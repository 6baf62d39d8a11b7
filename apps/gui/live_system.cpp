// The live system behind `pivot gui`: simulator in real time, servo session, control loop, encoders.
#include "live_system.hpp"

#include <pivot/robot/endoscope.hpp>
#include <pivot/vision/camera_model.hpp>

#include <opencv2/imgcodecs.hpp>

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <numbers>

namespace pivot::gui {
namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

constexpr double kHistogramBin_s = 10e-6;
constexpr std::size_t kHistogramBins = 20000;  // up to 200 ms
constexpr double kMaxLag_s = 0.05;             // the simulator drops behind the wall clock at most this much

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

json isometryJson(const Eigen::Isometry3d& T) {
  const Eigen::Vector3d p = T.translation();
  const Eigen::Quaterniond q(T.linear());
  return {{"position", {p.x(), p.y(), p.z()}}, {"quaternion_xyzw", {q.x(), q.y(), q.z(), q.w()}}};
}

json instrumentJson(const sim::InstrumentPose& pose) {
  return {{"yaw_rad", pose.yaw_rad}, {"pitch_rad", pose.pitch_rad}, {"insertion_m", pose.insertion_m}};
}

std::string encode(const cv::Mat& image, const std::string& extension, const std::vector<int>& params = {}) {
  std::vector<uchar> buffer;
  if (image.empty() || !cv::imencode(extension, image, buffer, params)) return {};
  return {buffer.begin(), buffer.end()};
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------
void FrameStore::publish(std::shared_ptr<const EncodedFrame> frame) {
  {
    std::lock_guard lock(mutex_);
    latest_ = std::move(frame);
    const auto now = Clock::now();
    recent_.push_back(now);
    while (!recent_.empty() && now - recent_.front() > std::chrono::seconds(1)) recent_.pop_front();
  }
  changed_.notify_all();
}

std::shared_ptr<const EncodedFrame> FrameStore::wait(std::uint64_t after_sequence, std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, timeout, [&] { return closed_ || (latest_ && latest_->sequence > after_sequence); });
  if (closed_ || !latest_ || latest_->sequence <= after_sequence) return nullptr;
  return latest_;
}

void FrameStore::close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
  }
  changed_.notify_all();
}

double FrameStore::fps() const {
  std::lock_guard lock(mutex_);
  if (recent_.size() < 2) return 0.0;
  const double span = seconds(recent_.back() - recent_.front());
  const double since_last = seconds(Clock::now() - recent_.back());
  if (since_last > 1.0) return 0.0;
  return span > 0 ? static_cast<double>(recent_.size() - 1) / span : 0.0;
}

// ---------------------------------------------------------------------------------------------------------
LiveSystem::LiveSystem(LiveOptions options) : options_(std::move(options)), period_histogram_(kHistogramBins, 0) {
  scope_ = robot::endoscopeByName(options_.sim.scope);
  const std::string urdf = options_.sim.urdf_path.empty() ? robot::defaultUrdfPath() : options_.sim.urdf_path;
  model_ = std::make_unique<robot::RobotModel>(robot::loadEndoscopeRobot(urdf, scope_));
  sim_ = std::make_unique<sim::Simulation>(options_.sim);

  const sim::EndoscopeCameraModel& optics = sim_->endoscopeCameraModel();
  Eigen::Matrix3d K;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K(r, c) = optics.K(r, c);
  vision::Vector5d D;
  for (int i = 0; i < 5; ++i) D[i] = optics.D(0, i);
  const vision::CameraModel camera = vision::makeCameraModel(K, D, optics.image_size, "endoscope");
  session_ = std::make_unique<servo::ServoSession>(*model_, scope_, camera, options_.session);

  // The paper's protocol: the trocar is where the tip is at the start pose, λ = 1.
  joint_state_ = sim_->robot().readJointState();
  if (const servo::Response r = session_->initialiseRcm(joint_state_); !r) {
    throw std::runtime_error(std::string("cannot initialise the RCM: ") + servo::describe(r.reason));
  }
  q_command_ = joint_state_.position;

  std::error_code ec;
  if (options_.load_graph_at_start && fs::is_regular_file(fs::path(options_.graph_dir) / "graph.json", ec)) {
    const Reply loaded = loadGraph();
    std::cerr << "pivot gui: graph " << options_.graph_dir << ": " << loaded.body.dump() << "\n";
  }
  rebuildGraphSnapshot();
}

LiveSystem::~LiveSystem() { shutdown(); }

void LiveSystem::start() {
  if (running_.exchange(true)) return;
  simulation_thread_ = std::thread([this] { simulationLoop(); });
  control_thread_ = std::thread([this] { controlLoop(); });
  encoder_thread_ = std::thread([this] { encoderLoop(); });
  vision_thread_ = std::thread([this] { visionLoop(); });
}

void LiveSystem::shutdown() {
  if (!running_.exchange(false)) return;
  raw_changed_.notify_all();
  endoscope_store_.close();
  overview_store_.close();
  for (std::thread* t : {&control_thread_, &vision_thread_, &encoder_thread_, &simulation_thread_}) {
    if (t->joinable()) t->join();
  }
  std::lock_guard lock(task_mutex_);
  tasks_.clear();
}

double LiveSystem::simTime() const {
  std::lock_guard lock(joint_mutex_);
  return joint_state_.time_s;
}

// ---------------------------------------------------------------------------------------------------------
// The simulation thread: the only one that touches sim_ once the threads run.
void LiveSystem::simulationLoop() {
  sim::Simulation& sim = *sim_;
  const double dt = 1.0 / options_.sim.physics_rate_hz;
  const double overview_dt = options_.overview_rate_hz > 0 ? 1.0 / options_.overview_rate_hz : 1e9;
  const double truth_dt = 0.02;
  const Clock::time_point wall0 = Clock::now();
  const double sim0 = sim.time();
  double offset = 0.0;  // ≤ 0: simulated time given up when the simulator could not keep up
  std::uint64_t applied_command = 0;
  std::uint64_t last_frame = ~std::uint64_t{0};
  double next_overview = sim.time();
  double next_truth = sim.time();
  std::uint64_t overview_sequence = 0;
  Eigen::VectorXd q_command;
  servo::JointState state;
  Clock::time_point rtf_wall = wall0;
  double rtf_sim = sim0;

  while (running_) {
    // Scene controls posted by HTTP threads.
    std::deque<std::packaged_task<Reply(sim::Simulation&)>> tasks;
    {
      std::lock_guard lock(task_mutex_);
      tasks.swap(tasks_);
    }
    for (auto& task : tasks) task(sim);

    // Physics up to the wall clock, applying the newest joint command at each step.
    double target = sim0 + seconds(Clock::now() - wall0) + offset;
    if (target - sim.time() > kMaxLag_s) {
      offset -= target - sim.time() - kMaxLag_s;
      target = sim.time() + kMaxLag_s;
    }
    std::uint64_t waiting_for = 0;
    double wait_until_s = 0.0;
    {
      std::lock_guard lock(raw_mutex_);
      waiting_for = raw_.endoscope.sequence;
      wait_until_s = raw_.endoscope.time_s + 1.0 / options_.sim.camera_rate_hz;
    }
    const bool vision_behind = options_.pace_by_vision && waiting_for > vision_done_.load();
    if (vision_behind) target = std::min(target, wait_until_s);
    while (sim.time() + 0.5 * dt <= target && running_) {
      {
        std::lock_guard lock(command_mutex_);
        if (command_sequence_ != applied_command) {
          applied_command = command_sequence_;
          q_command = q_command_;
        }
      }
      if (q_command.size() > 0) sim.robot().commandJointPositions(q_command);
      sim.step(dt);
      state = sim.robot().readJointState();
      std::lock_guard lock(joint_mutex_);
      joint_state_ = state;
    }

    // Images: the endoscope frame at its rate (rendered on demand), the overview at its own.
    servo::Frame frame;
    if (sim.endoscopeCamera().latestFrame(frame) && frame.sequence != last_frame) {
      last_frame = frame.sequence;
      frame.image = frame.image.clone();  // the simulator may reuse its buffer
      const sim::GroundTruth truth = sim.groundTruth();
      {
        std::lock_guard lock(raw_mutex_);
        raw_.endoscope = frame;
        raw_.endoscope_state = state.valid ? state : sim.robot().readJointState();
        raw_.camera_world = truth.T_world_camera;
        raw_.camera_phantom = truth.T_world_phantom.inverse() * truth.T_world_camera;
      }
      raw_changed_.notify_all();
    }
    if (sim.time() >= next_overview) {
      next_overview = sim.time() + overview_dt;
      cv::Mat overview = sim.overviewImage().clone();
      {
        std::lock_guard lock(raw_mutex_);
        raw_.overview = overview;
        raw_.overview_sequence = ++overview_sequence;
        raw_.overview_time_s = sim.time();
      }
      raw_changed_.notify_all();
    }
    if (sim.time() >= next_truth) {
      next_truth = sim.time() + truth_dt;
      const sim::GroundTruth truth = sim.groundTruth();
      json instruments = json::array();
      for (int i = 0; i < 2; ++i) instruments.push_back(instrumentJson(truth.instruments[static_cast<std::size_t>(i)]));
      const Eigen::Isometry3d T_phantom_camera = truth.T_world_phantom.inverse() * truth.T_world_camera;
      json j = {{"time_s", truth.time_s},
                {"rcm_deviation_m", truth.rcm_deviation_m},
                {"insertion_m", truth.insertion_m},
                {"camera_world", isometryJson(truth.T_world_camera)},
                {"camera_phantom", isometryJson(T_phantom_camera)},
                {"phantom", {{"rotation_rad", truth.phantom.rotation_rad}, {"tilt_rad", truth.phantom.tilt_rad}}},
                {"instruments", std::move(instruments)}};
      const auto now = Clock::now();
      std::lock_guard lock(truth_mutex_);
      truth_ = std::move(j);
      if (now - rtf_wall > std::chrono::seconds(1)) {
        real_time_factor_ = (sim.time() - rtf_sim) / seconds(now - rtf_wall);
        rtf_wall = now;
        rtf_sim = sim.time();
      }
      if (gl_backend_.empty()) gl_backend_ = sim.glBackend();
    }

    // Sleep until the next physics step is due.
    const double next_step_sim = sim.time() + dt;
    const auto due = wall0 + std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double>(next_step_sim - sim0 - offset));
    if (vision_behind && sim.time() + 0.5 * dt > target) {
      std::this_thread::sleep_for(std::chrono::microseconds(500));  // waiting for the vision thread
    } else {
      std::this_thread::sleep_until(due);
    }
  }
}

// ---------------------------------------------------------------------------------------------------------
// The control loop: wall-clock 200 Hz, mailboxes only. One controller step per new joint state (as with
// FRI, where each step answers one measurement); an iteration without a new state does nothing.
void LiveSystem::controlLoop() {
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / options_.control_rate_hz));
  if (options_.realtime_priority) {
    sched_param param{};
    param.sched_priority = 20;
    realtime_ = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
  }
  servo::JointState state;
  {
    std::lock_guard lock(joint_mutex_);
    state = joint_state_;
  }
  double last_time = -1.0;
  Clock::time_point next = Clock::now();
  Clock::time_point previous_start{};
  while (running_) {
    const Clock::time_point start = Clock::now();
    {
      std::lock_guard lock(joint_mutex_);
      state.time_s = joint_state_.time_s;
      state.valid = joint_state_.valid;
      state.position = joint_state_.position;  // same size: no allocation
      state.velocity = joint_state_.velocity;
    }
    bool stepped = false;
    servo::ControlCommand command;
    if (state.valid && state.time_s > last_time) {
      last_time = state.time_s;
      command = session_->controlStep(state);
      std::lock_guard lock(command_mutex_);
      q_command_ = command.q_command;
      ++command_sequence_;
      stepped = true;
    }
    const Clock::time_point end = Clock::now();
    {
      std::lock_guard lock(stats_mutex_);
      if (previous_start != Clock::time_point{}) {
        const double p = seconds(start - previous_start);
        const auto bin = std::min<std::size_t>(static_cast<std::size_t>(p / kHistogramBin_s), kHistogramBins - 1);
        ++period_histogram_[bin];
        ++stats_.steps;
        stats_.mean_period_s += (p - stats_.mean_period_s) / static_cast<double>(stats_.steps);
        stats_.max_period_s = std::max(stats_.max_period_s, p);
        stats_.max_step_duration_s = std::max(stats_.max_step_duration_s, seconds(end - start));
      }
      if (stepped) {
        qd_norm_ = command.qd_command.size() ? command.qd_command.norm() : 0.0;
        moving_ = command.moving;
        if (command.moving) last_moving_time_s_ = state.time_s;
      }
    }
    previous_start = start;
    next += period;
    if (Clock::now() > next + period) next = Clock::now();  // overran: do not try to catch up
    std::this_thread::sleep_until(next);
  }
}

LoopStats LiveSystem::controlLoopStats() const {
  std::lock_guard lock(stats_mutex_);
  LoopStats stats = stats_;
  const std::uint64_t rank = static_cast<std::uint64_t>(std::ceil(0.99 * static_cast<double>(stats.steps)));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < period_histogram_.size(); ++i) {
    seen += period_histogram_[i];
    if (seen >= rank && rank > 0) {
      stats.p99_period_s = static_cast<double>(i + 1) * kHistogramBin_s;
      break;
    }
  }
  return stats;
}

void LiveSystem::resetControlLoopStats() {
  std::lock_guard lock(stats_mutex_);
  std::fill(period_histogram_.begin(), period_histogram_.end(), 0);
  stats_ = {};
}

double LiveSystem::realTimeFactor() const {
  std::lock_guard lock(truth_mutex_);
  return real_time_factor_;
}

std::string LiveSystem::glBackend() const {
  std::lock_guard lock(truth_mutex_);
  return gl_backend_;
}

// ---------------------------------------------------------------------------------------------------------
// Encoder: each new image JPEG-encoded once, shared by every viewer.
void LiveSystem::encoderLoop() {
  std::uint64_t endoscope_done = 0, overview_done = 0;
  std::uint64_t endoscope_published = 0;
  const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality};
  while (running_) {
    cv::Mat endoscope, overview;
    double endoscope_time = 0, overview_time = 0;
    std::uint64_t overview_sequence = 0;
    {
      std::unique_lock lock(raw_mutex_);
      raw_changed_.wait_for(lock, std::chrono::milliseconds(200), [&] {
        return !running_ || (raw_.endoscope.sequence != endoscope_done && !raw_.endoscope.image.empty()) ||
               raw_.overview_sequence != overview_done;
      });
      if (!running_) break;
      if (raw_.endoscope.sequence != endoscope_done && !raw_.endoscope.image.empty()) {
        endoscope_done = raw_.endoscope.sequence;
        endoscope = raw_.endoscope.image;
        endoscope_time = raw_.endoscope.time_s;
      }
      if (raw_.overview_sequence != overview_done) {
        overview_done = overview_sequence = raw_.overview_sequence;
        overview = raw_.overview;
        overview_time = raw_.overview_time_s;
      }
    }
    if (!endoscope.empty()) {
      auto frame = std::make_shared<EncodedFrame>();
      frame->jpeg = encode(endoscope, ".jpg", params);
      frame->sequence = ++endoscope_published;
      frame->time_s = endoscope_time;
      endoscope_store_.publish(std::move(frame));
    }
    if (!overview.empty()) {
      auto frame = std::make_shared<EncodedFrame>();
      frame->jpeg = encode(overview, ".jpg", params);
      frame->sequence = overview_sequence;
      frame->time_s = overview_time;
      overview_store_.publish(std::move(frame));
    }
  }
}

// Vision: the session's camera-rate work on the newest frame.
void LiveSystem::visionLoop() {
  std::uint64_t done = ~std::uint64_t{0};
  std::deque<Clock::time_point> recent;
  while (running_) {
    servo::Frame frame;
    {
      std::unique_lock lock(raw_mutex_);
      raw_changed_.wait_for(lock, std::chrono::milliseconds(200), [&] {
        return !running_ || (!raw_.endoscope.image.empty() && raw_.endoscope.sequence != done);
      });
      if (!running_) break;
      if (raw_.endoscope.image.empty() || raw_.endoscope.sequence == done) continue;
      frame = raw_.endoscope;
      done = frame.sequence;
    }
    session_->processFrame(frame);
    vision_done_ = frame.sequence;
    vision_latency_s_ = simTime() - frame.time_s;
    const auto now = Clock::now();
    recent.push_back(now);
    while (recent.size() > 1 && now - recent.front() > std::chrono::seconds(1)) recent.pop_front();
    vision_rate_hz_ = recent.size() > 1 ? static_cast<double>(recent.size() - 1) / seconds(recent.back() - recent.front()) : 0.0;
  }
}

// ---------------------------------------------------------------------------------------------------------
std::shared_ptr<const EncodedFrame> LiveSystem::nextFrame(Stream stream, std::uint64_t after_sequence,
                                                          std::chrono::milliseconds timeout) {
  return (stream == Stream::Endoscope ? endoscope_store_ : overview_store_).wait(after_sequence, timeout);
}

json LiveSystem::state() {
  const servo::Feedback fb = session_->feedback();
  json s;
  s["state"] = servo::toString(fb.state);
  s["reason"] = servo::toString(fb.reason);
  s["reason_text"] = fb.reason == servo::Reason::None ? "" : servo::describe(fb.reason);
  s["current_vertex"] = fb.current_vertex;
  s["target_vertex"] = fb.target_vertex;
  s["path"] = fb.path;
  s["path_index"] = fb.path_index;
  s["mpd_px"] = fb.mpd_px;
  s["inliers"] = fb.inliers;
  s["homography_valid"] = fb.homography_valid;
  s["task_error"] = std::vector<double>(fb.task_error.data(), fb.task_error.data() + 6);
  s["rcm_deviation_m"] = fb.rcm_deviation_m;
  s["lambda"] = fb.lambda;
  s["time_s"] = fb.time_s;
  s["rcm_initialised"] = fb.rcm_initialised;
  const auto [final_mean, final_std] = session_->finalMpd();
  s["final_mpd_px"] = {final_mean, final_std};
  {
    std::lock_guard lock(stats_mutex_);
    s["velocity"] = {{"qd_norm", qd_norm_}, {"moving", moving_}, {"last_moving_time_s", last_moving_time_s_}};
  }
  const LoopStats loop = controlLoopStats();
  s["control_loop"] = {{"rate_hz", options_.control_rate_hz},
                       {"realtime", realtime_.load()},
                       {"steps", loop.steps},
                       {"mean_period_ms", loop.mean_period_s * 1e3},
                       {"p99_period_ms", loop.p99_period_s * 1e3},
                       {"max_period_ms", loop.max_period_s * 1e3}};
  s["camera"] = {{"fps", endoscope_store_.fps()}, {"overview_fps", overview_store_.fps()},
                 {"vision_hz", vision_rate_hz_.load()},
                 {"vision_latency_s", vision_latency_s_.load()},
                 {"paced_by_vision", options_.pace_by_vision}};
  {
    std::lock_guard lock(truth_mutex_);
    s["ground_truth"] = truth_;
    s["real_time_factor"] = real_time_factor_;
  }
  s["sim_time_s"] = simTime();
  {
    std::lock_guard lock(graph_mutex_);
    s["graph_version"] = graph_version_;
  }
  return s;
}

void LiveSystem::rebuildGraphSnapshot() {
  const servo::ViewGraph graph = session_->graphSnapshot();
  json views = json::array();
  std::map<int, cv::Mat> images;
  for (int id = 0; id < graph.numViews(); ++id) {
    if (!graph.hasView(id)) continue;
    const servo::View& view = graph.view(id);
    views.push_back({{"id", id},
                     {"capture_time_s", view.capture_time_s},
                     {"joint_positions", std::vector<double>(view.joint_positions.data(),
                                                             view.joint_positions.data() + view.joint_positions.size())}});
    images[id] = view.image;
  }
  json edges = json::array();
  for (const servo::Edge& e : graph.edges()) edges.push_back({{"a", e.a}, {"b", e.b}, {"inliers", e.inliers}});
  std::lock_guard lock(graph_mutex_);
  ++graph_version_;
  graph_json_ = {{"version", graph_version_}, {"views", std::move(views)}, {"edges", std::move(edges)}};
  view_images_ = std::move(images);
  view_png_.clear();
}

json LiveSystem::graph() {
  std::lock_guard lock(graph_mutex_);
  return graph_json_;
}

std::optional<std::string> LiveSystem::viewPng(int id) {
  cv::Mat image;
  int version = 0;
  {
    std::lock_guard lock(graph_mutex_);
    if (const auto it = view_png_.find(id); it != view_png_.end()) return it->second;
    const auto it = view_images_.find(id);
    if (it == view_images_.end()) return std::nullopt;
    image = it->second;
    version = graph_version_;
  }
  std::string png = encode(image, ".png");
  std::lock_guard lock(graph_mutex_);
  if (graph_version_ == version) view_png_[id] = png;
  return png;
}

Reply LiveSystem::refusal(servo::Reason reason) const {
  const int status = reason == servo::Reason::UnknownVertex    ? 404
                     : reason == servo::Reason::InvalidRequest ? 400
                                                               : 409;
  return Reply::refused(status, servo::toString(reason), servo::describe(reason));
}


Reply LiveSystem::twist(const std::array<double, 6>& twist_camera) {
  const servo::Vector6d twist = Eigen::Map<const servo::Vector6d>(twist_camera.data());
  const servo::Response r = session_->setManualTwist(twist, simTime());
  if (!r) return refusal(r.reason);
  return Reply::ok();
}

Reply LiveSystem::capture() {
  std::lock_guard operation(operation_mutex_);
  servo::Frame frame;
  servo::JointState state;
  Eigen::Isometry3d camera_world, camera_phantom;
  {
    std::lock_guard lock(raw_mutex_);
    frame = raw_.endoscope;
    state = raw_.endoscope_state;
    camera_world = raw_.camera_world;
    camera_phantom = raw_.camera_phantom;
  }
  if (frame.image.empty()) return Reply::refused(409, "no_frame", "no camera frame yet");
  const servo::Response r = session_->capture(frame, state);
  if (!r) return refusal(r.reason);
  session_->annotateView(r.vertex, camera_world, camera_phantom);  // evaluation only (graph.json)
  rebuildGraphSnapshot();
  std::lock_guard lock(graph_mutex_);
  return Reply::ok({{"vertex", r.vertex}, {"views", graph_json_["views"].size()}});
}

Reply LiveSystem::execute(int target) {
  std::lock_guard operation(operation_mutex_);
  const servo::Response r = session_->execute(target);
  if (!r) return refusal(r.reason);
  const servo::Feedback fb = session_->feedback();
  return Reply::ok({{"target", target}, {"path", fb.path}});
}

Reply LiveSystem::stop() {
  session_->cancel();
  return Reply::ok({{"state", servo::toString(session_->feedback().state)}});
}

Reply LiveSystem::clearFault() {
  if (!session_->clearFault()) {
    return Reply::refused(409, "fault_persists", "the fault's cause is still present");
  }
  return Reply::ok({{"state", servo::toString(session_->feedback().state)}});
}

Reply LiveSystem::saveGraph() {
  std::lock_guard operation(operation_mutex_);
  const servo::ViewGraph graph = session_->graphSnapshot();
  try {
    graph.save(options_.graph_dir);
  } catch (const std::exception& e) {
    return Reply::refused(500, "save_failed", e.what());
  }
  return Reply::ok({{"dir", fs::absolute(options_.graph_dir).string()}, {"views", graph.numViews()}});
}

Reply LiveSystem::loadGraph() {
  std::lock_guard operation(operation_mutex_);
  std::optional<servo::ViewGraph> graph;
  try {
    const vision::HomographyEstimator estimator(session_->params().homography);
    graph = servo::ViewGraph::load(options_.graph_dir, estimator);
  } catch (const std::exception& e) {
    return Reply::refused(409, "load_failed", e.what());
  }
  const int views = graph->numViews();
  const servo::Response r = session_->replaceGraph(std::move(*graph));
  if (!r) return refusal(r.reason);
  rebuildGraphSnapshot();
  return Reply::ok({{"dir", fs::absolute(options_.graph_dir).string()}, {"views", views}});
}

// ---------------------------------------------------------------------------------------------------------
// Simulator controls, run on the simulation thread.
Reply LiveSystem::onSimulation(std::function<Reply(sim::Simulation&)> task) {
  std::packaged_task<Reply(sim::Simulation&)> packaged(std::move(task));
  std::future<Reply> result = packaged.get_future();
  {
    std::lock_guard lock(task_mutex_);
    if (!running_) return Reply::refused(503, "not_running", "the simulator is not running");
    tasks_.push_back(std::move(packaged));
  }
  if (result.wait_for(std::chrono::seconds(2)) != std::future_status::ready) {
    return Reply::refused(503, "busy", "the simulator did not answer in time");
  }
  try {
    return result.get();
  } catch (const std::exception& e) {
    return Reply::refused(503, "not_running", e.what());
  }
}

json LiveSystem::simInfo() {
  json truth;
  {
    std::lock_guard lock(truth_mutex_);
    truth = truth_;
  }
  json instruments = json::array();
  for (int i = 0; i < 2; ++i) {
    json instrument = {{"index", i}, {"name", "instrument " + std::to_string(i + 1)}};
    if (truth.contains("instruments")) instrument["pose"] = truth["instruments"][static_cast<std::size_t>(i)];
    instruments.push_back(std::move(instrument));
  }
  return {{"instruments", std::move(instruments)},
          {"phantom", truth.value("phantom", json::object())},
          {"phantom_actions", {"cw", "ccw", "tilt", "reset"}},
          {"instrument_actions", {"insert", "retract", "move", "hold"}},
          {"graph_dir", fs::absolute(options_.graph_dir).string()},
          {"gl_backend", glBackend()}};
}

Reply LiveSystem::simInstrument(int index, const std::string& action) {
  if (index < 0 || index > 1) return Reply::refused(404, "unknown_instrument", "instruments: 0, 1");
  if (action != "insert" && action != "retract" && action != "move" && action != "hold") {
    return Reply::refused(400, "bad_action", "instrument actions: insert, retract, move, hold");
  }
  return onSimulation([index, action](sim::Simulation& sim) {
    // Depths and sweep as in pivot scenario's tool motion: the tips reach the organs at about 0.15 m.
    constexpr double kStep_m = 0.05, kMaxInsertion_m = 0.15, kSweep_rad = 0.10;
    const double t = sim.time();
    const sim::InstrumentPose now = sim.instrumentPose(index);
    std::vector<sim::InstrumentWaypoint> path{{t, now}};
    sim::InstrumentPose goal = now;
    if (action == "insert") {
      goal.insertion_m = std::min(std::max(now.insertion_m, 0.0) + kStep_m, kMaxInsertion_m);
      path.push_back({t + 1.0, goal});
    } else if (action == "retract") {
      goal.insertion_m = 0.0;
      path.push_back({t + 1.0, goal});
    } else if (action == "move") {
      sim::InstrumentPose left = now, right = now;
      left.yaw_rad += kSweep_rad;
      right.yaw_rad -= kSweep_rad;
      right.pitch_rad += 0.5 * kSweep_rad;
      path.push_back({t + 1.0, left});
      path.push_back({t + 3.0, right});
      path.push_back({t + 4.0, now});
    } else {  // hold
      sim.setInstrumentPose(index, now);
      return Reply::ok({{"pose", instrumentJson(now)}});
    }
    sim.setInstrumentPath(index, std::move(path));
    return Reply::ok({{"pose", instrumentJson(goal)}});
  });
}

Reply LiveSystem::simPhantom(const std::string& action) {
  if (action != "cw" && action != "ccw" && action != "tilt" && action != "reset") {
    return Reply::refused(400, "bad_action", "phantom actions: cw, ccw, tilt, reset");
  }
  return onSimulation([action](sim::Simulation& sim) {
    constexpr double kTurn_rad = 15.0 * std::numbers::pi / 180.0;
    constexpr double kMaxTurn_rad = 60.0 * std::numbers::pi / 180.0;
    constexpr double kTilt_rad = 10.0 * std::numbers::pi / 180.0;
    sim::PhantomPose pose = sim.phantomPose();
    if (action == "cw") pose.rotation_rad = std::max(pose.rotation_rad - kTurn_rad, -kMaxTurn_rad);  // seen from above
    if (action == "ccw") pose.rotation_rad = std::min(pose.rotation_rad + kTurn_rad, kMaxTurn_rad);
    if (action == "tilt") pose.tilt_rad = std::abs(pose.tilt_rad) > 1e-6 ? 0.0 : kTilt_rad;
    if (action == "reset") pose = {};
    sim.movePhantomTo(pose, 2.0);
    return Reply::ok({{"phantom", {{"rotation_rad", pose.rotation_rad}, {"tilt_rad", pose.tilt_rad}}}});
  });
}

}  // namespace pivot::gui
