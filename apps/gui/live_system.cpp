// The live system behind `pivot gui`: simulator in real time, servo session, control loop, encoders.
#include "live_system.hpp"

#include <pivot/robot/endoscope.hpp>
#include <pivot/runtime/backend_factory.hpp>
#if PIVOT_GUI_HAVE_DDS
#include <pivot/dds/backends.hpp>
#endif
#include <pivot/sim/backend.hpp>
#if PIVOT_GUI_HAVE_VIDEO
#include <pivot/video/backend.hpp>
#endif

#include <opencv2/imgcodecs.hpp>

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

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

json isometryJson(const Eigen::Isometry3d& T) {
  const Eigen::Vector3d p = T.translation();
  const Eigen::Quaterniond q(T.linear());
  return {{"position", {p.x(), p.y(), p.z()}}, {"quaternion_xyzw", {q.x(), q.y(), q.z(), q.w()}}};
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
LiveSystem::LiveSystem(LiveOptions options) : options_(std::move(options)) {
  scope_ = robot::endoscopeByName(options_.scope);
  const std::string urdf = options_.urdf_path.empty() ? robot::defaultUrdfPath() : options_.urdf_path;
  model_ = std::make_unique<robot::RobotModel>(robot::loadEndoscopeRobot(urdf, scope_));

  runtime::BackendFactory factory;
  sim::registerBackends(factory);
#if PIVOT_GUI_HAVE_DDS
  dds::registerBackends(factory);
#endif
#if PIVOT_GUI_HAVE_VIDEO
  video::registerBackends(factory);
#endif
  runtime::BackendRequest request;
  request.robot = options_.robot;
  request.camera = options_.camera;
  request.ventilator = options_.ventilator;
  request.model = model_.get();
  request.urdf_path = urdf;
  request.scope = options_.scope;
  request.options = options_.backend_options;
  if (runtime::splitBackendName(options_.robot).first == "sim") {
    request.options["realtime"] = "1";  // the GUI runs the world with the wall clock
    request.options["pace_by_vision"] = options_.pace_by_vision ? "1" : "0";
    request.options["overview_rate_hz"] = std::to_string(options_.overview_rate_hz);
  }
  runtime_ = std::make_unique<runtime::Runtime>(*model_, scope_, factory.make(request), options_.session, options_.runtime);

  // The paper's protocol: the trocar is where the tip is at the start pose, λ = 1.
  if (const servo::Response r = runtime_->initialiseRcm(); !r) {
    throw std::runtime_error(std::string("cannot initialise the RCM: ") + servo::describe(r.reason));
  }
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
  runtime_->start();
  encoder_thread_ = std::thread([this] { encoderLoop(); });
}

void LiveSystem::shutdown() {
  if (!running_.exchange(false)) return;
  endoscope_store_.close();
  overview_store_.close();
  if (encoder_thread_.joinable()) encoder_thread_.join();
  runtime_->shutdown();
}

LoopStats LiveSystem::controlLoopStats() const {
  const runtime::Telemetry t = runtime_->telemetry();
  LoopStats s;
  s.steps = t.stat_periods;
  s.mean_period_s = t.mean_period_s;
  s.max_period_s = t.max_period_s;
  s.p99_period_s = t.p99_period_s;
  s.max_step_duration_s = t.max_tick_work_s;
  return s;
}

void LiveSystem::resetControlLoopStats() { runtime_->resetLoopStats(); }

double LiveSystem::realTimeFactor() const {
  std::lock_guard lock(rtf_mutex_);
  return rtf_;
}

// ---------------------------------------------------------------------------------------------------------
// Encoder: each new image JPEG-encoded once, shared by every viewer. It reads the camera port (a
// latest-value mailbox on every wall-clock backend) and the world's overview, never the control loop.
void LiveSystem::encoderLoop() {
  const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality};
  runtime::CameraPort& camera = *runtime_->backends().camera;
  runtime::WorldPort* world = runtime_->backends().world.get();
  const double overview_period = options_.overview_rate_hz > 0 ? 1.0 / options_.overview_rate_hz : 1e300;
  std::uint64_t endoscope_done = ~std::uint64_t{0}, endoscope_published = 0, overview_published = 0;
  const uchar* overview_done = nullptr;
  auto next_overview = Clock::now();
  auto rtf_wall = Clock::now();
  double rtf_clock = runtime_->clock().now();
  while (running_) {
    runtime::Frame frame;
    if (camera.latestFrame(frame) && frame.sequence != endoscope_done && !frame.image.empty()) {
      endoscope_done = frame.sequence;
      auto encoded = std::make_shared<EncodedFrame>();
      encoded->jpeg = encode(frame.image, ".jpg", params);
      encoded->sequence = ++endoscope_published;
      encoded->time_s = frame.time_s;
      endoscope_store_.publish(std::move(encoded));
    }
    const auto now = Clock::now();
    if (world && now >= next_overview) {
      next_overview = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(overview_period));
      const cv::Mat overview = world->overviewImage();
      if (!overview.empty() && overview.data != overview_done) {
        overview_done = overview.data;
        auto encoded = std::make_shared<EncodedFrame>();
        encoded->jpeg = encode(overview, ".jpg", params);
        encoded->sequence = ++overview_published;
        encoded->time_s = runtime_->clock().now();
        overview_store_.publish(std::move(encoded));
      }
    }
    if (now - rtf_wall > std::chrono::seconds(1)) {
      const double clock_now = runtime_->clock().now();
      std::lock_guard lock(rtf_mutex_);
      rtf_ = (clock_now - rtf_clock) / seconds(now - rtf_wall);
      rtf_wall = now;
      rtf_clock = clock_now;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

// ---------------------------------------------------------------------------------------------------------
std::shared_ptr<const EncodedFrame> LiveSystem::nextFrame(Stream stream, std::uint64_t after_sequence,
                                                          std::chrono::milliseconds timeout) {
  return (stream == Stream::Endoscope ? endoscope_store_ : overview_store_).wait(after_sequence, timeout);
}

json LiveSystem::state() {
  runtime::Telemetry t = runtime_->telemetry();
  // The session's own state now, not the last tick's snapshot of it: a client that reads the state after
  // an accepted capture or execute sees it (the tick publishes its snapshot up to a period later).
  runtime_->session().feedback(t.session);
  const servo::Feedback& fb = t.session;
  json s;
  s["state"] = servo::toString(fb.state);
  s["reason"] = servo::toString(fb.reason);
  s["reason_text"] = fb.reason == servo::Reason::None ? "" : servo::describe(fb.reason);
  s["current_vertex"] = fb.current_vertex;
  s["target_vertex"] = fb.target_vertex;
  s["path"] = fb.path;
  s["path_index"] = fb.path_index;
  s["mpd_px"] = fb.mpd_px;
  s["mpd_final_px"] = fb.mpd_final_px;  // the final convergence threshold in force
  s["inliers"] = fb.inliers;
  s["homography_valid"] = fb.homography_valid;
  s["task_error"] = std::vector<double>(fb.task_error.data(), fb.task_error.data() + 6);
  s["rcm_deviation_m"] = fb.rcm_deviation_m;
  s["lambda"] = fb.lambda;
  s["time_s"] = fb.time_s;
  s["rcm_initialised"] = fb.rcm_initialised;
  s["final_mpd_px"] = {t.final_mpd_px.first, t.final_mpd_px.second};
  s["velocity"] = {{"qd_norm", t.qd_command_norm}, {"moving", t.moving}, {"last_moving_time_s", t.last_moving_time_s}};
  s["robot"] = {{"backend", runtime_->backends().robot->name()},
                {"link", runtime::toString(t.robot_link)},
                {"joint_state_age_s", t.joint_state_age_s},
                {"q", std::vector<double>(t.q.data(), t.q.data() + t.q.size())},
                {"commands_sent", t.commands_sent},
                {"commands_refused", t.commands_refused}};
  s["control_loop"] = {{"rate_hz", t.period_s > 0 ? 1.0 / t.period_s : 0.0},
                       {"realtime", t.realtime},
                       {"steps", t.ticks},
                       {"mean_period_ms", t.mean_period_s * 1e3},
                       {"p99_period_ms", t.p99_period_s * 1e3},
                       {"max_period_ms", t.max_period_s * 1e3},
                       {"max_tick_ms", t.max_tick_work_s * 1e3}};
  s["camera"] = {{"backend", runtime_->backends().camera->name()},
                 {"fps", endoscope_store_.fps()},
                 {"overview_fps", overview_store_.fps()},
                 {"vision_hz", t.vision_rate_hz},
                 {"vision_latency_s", t.vision_latency_s},
                 {"frames_dropped", t.frames_dropped},
                 {"paced_by_vision", options_.pace_by_vision}};
  // The servo's options beyond the paper (pivot gui --trocar-following / --breathing-compensation) and whether
  // the breathing compensation is being applied now (docs/method.md §respiratory-compensation).
  const servo::SessionParams& params = runtime_->session().params();
  s["servo_options"] = {{"trocar_following", params.trocar_following},
                        {"breathing_compensation", params.breathing_compensation.enabled},
                        {"breathing_compensating", fb.breathing_compensating}};
  if (runtime::VentilatorPort* ventilator = runtime_->backends().ventilator.get()) {
    s["ventilator"] = {{"backend", ventilator->name()}};
  } else {
    s["ventilator"] = nullptr;
  }
  if (runtime::WorldPort* world = runtime_->backends().world.get()) {
    const runtime::WorldTruth truth = world->truth();
    const Eigen::Isometry3d T_phantom_camera = truth.T_world_phantom.inverse() * truth.T_world_camera;
    s["ground_truth"] = {{"time_s", truth.time_s},
                         {"rcm_deviation_m", truth.rcm_deviation_m},
                         {"wall_force_n", truth.wall_force_n},
                         {"insertion_m", truth.insertion_m},
                         {"camera_world", isometryJson(truth.T_world_camera)},
                         {"camera_phantom", isometryJson(T_phantom_camera)}};
  } else {
    s["ground_truth"] = json::object();
  }
  s["real_time_factor"] = realTimeFactor();
  s["sim_time_s"] = t.time_s;
  {
    std::lock_guard lock(graph_mutex_);
    s["graph_version"] = graph_version_;
  }
  return s;
}

void LiveSystem::rebuildGraphSnapshot() {
  const servo::ViewGraph graph = runtime_->session().graphSnapshot();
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
  // The runtime stamps the twist with its clock's now(), at or after this reading: the dead-man ends the
  // motion manual_twist_timeout_s after the stamp unless a new twist comes.
  const double time_s = runtime_->clock().now();
  const servo::Response r = runtime_->twist(twist);
  if (!r) return refusal(r.reason);
  return Reply::ok({{"time_s", time_s}});
}

Reply LiveSystem::capture() {
  std::lock_guard operation(operation_mutex_);
  std::optional<runtime::WorldTruth> truth;
  if (runtime::WorldPort* world = runtime_->backends().world.get()) truth = world->truth();
  const servo::Response r = runtime_->capture();
  if (!r) {
    if (r.reason == servo::Reason::FramesLost) return Reply::refused(409, "no_frame", "no camera frame yet");
    return refusal(r.reason);
  }
  if (truth) {  // evaluation only (graph.json)
    runtime_->session().annotateView(r.vertex, truth->T_world_camera, truth->T_world_tissue.inverse() * truth->T_world_camera);
  }
  rebuildGraphSnapshot();
  std::lock_guard lock(graph_mutex_);
  return Reply::ok({{"vertex", r.vertex}, {"views", graph_json_["views"].size()}});
}

Reply LiveSystem::execute(int target) {
  std::lock_guard operation(operation_mutex_);
  const servo::Response r = runtime_->execute(target);
  if (!r) return refusal(r.reason);
  const servo::Feedback fb = runtime_->session().feedback();
  return Reply::ok({{"target", target}, {"path", fb.path}});
}

Reply LiveSystem::stop() {
  runtime_->stop();
  return Reply::ok({{"state", servo::toString(runtime_->session().feedback().state)}});
}

Reply LiveSystem::clearFault() {
  if (!runtime_->clearFault()) {
    return Reply::refused(409, "fault_persists", "the fault's cause is still present");
  }
  return Reply::ok({{"state", servo::toString(runtime_->session().feedback().state)}});
}

Reply LiveSystem::saveGraph() {
  std::lock_guard operation(operation_mutex_);
  const servo::ViewGraph graph = runtime_->session().graphSnapshot();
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
    const vision::HomographyEstimator estimator(runtime_->session().params().homography);
    graph = servo::ViewGraph::load(options_.graph_dir, estimator, servo::GraphLimits::forRobot(*model_));  // DOF and joint limits of this arm
  } catch (const std::exception& e) {
    return Reply::refused(409, "load_failed", e.what());
  }
  const int views = graph->numViews();
  const servo::Response r = runtime_->session().replaceGraph(std::move(*graph));
  if (!r) return refusal(r.reason);
  rebuildGraphSnapshot();
  return Reply::ok({{"dir", fs::absolute(options_.graph_dir).string()}, {"views", views}});
}

// ---------------------------------------------------------------------------------------------------------
// Scene controls: whatever the backend's world offers (the simulator's); none on a real system.
Reply LiveSystem::worldControl(const std::string& target, const std::string& action) {
  runtime::WorldPort* world = runtime_->backends().world.get();
  if (!world) return Reply::refused(404, "no_world", "this system has no simulated world");
  bool known_target = false, known_action = false;
  for (const runtime::WorldControl& c : world->controls()) {
    if (c.target != target) continue;
    known_target = true;
    known_action = std::find(c.actions.begin(), c.actions.end(), action) != c.actions.end();
  }
  if (!known_target) return Reply::refused(404, "unknown_target", "no scene control '" + target + "'");
  if (!known_action) return Reply::refused(400, "bad_action", "unknown action '" + action + "' for " + target);
  if (const std::string error = world->act(target, action); !error.empty()) return Reply::refused(503, "busy", error);
  return Reply::ok({{"target", target}, {"action", action}});
}

json LiveSystem::worldInfo() {
  runtime::WorldPort* world = runtime_->backends().world.get();
  if (!world) return json::object();
  json controls = json::array();
  json instruments = json::array();
  for (const runtime::WorldControl& c : world->controls()) {
    controls.push_back({{"target", c.target}, {"actions", c.actions}});
    if (c.target.rfind("instrument:", 0) == 0) {
      const int index = std::stoi(c.target.substr(11));
      instruments.push_back({{"index", index}, {"name", "instrument " + std::to_string(index + 1)}});
    }
  }
  return {{"instruments", std::move(instruments)},
          {"controls", std::move(controls)},
          {"phantom_actions", {"cw", "ccw", "tilt", "reset"}},
          {"instrument_actions", {"insert", "retract", "move", "hold"}},
          {"graph_dir", fs::absolute(options_.graph_dir).string()}};
}

}  // namespace pivot::gui
