#include <pivot/dds/peers.hpp>

#include "domain_impl.hpp"
#include "messages.hpp"

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

namespace pivot::dds {
namespace {

using detail::QosProfile;

std::string nsTopic(const std::string& ns, const std::string& name) {
  std::string clean = ns;
  while (!clean.empty() && clean.front() == '/') clean.erase(clean.begin());
  while (!clean.empty() && clean.back() == '/') clean.pop_back();
  return detail::rosTopic(clean.empty() ? "/" + name : "/" + clean + "/" + name);
}

char* text(const std::string& s) { return const_cast<char*>(s.c_str()); }

detail::HeaderMsg header(double stamp_s, const std::string& frame_id) {
  detail::HeaderMsg h{};
  h.stamp = detail::toTimeMsg(stamp_s);
  h.frame_id = text(frame_id);
  return h;
}

template <std::size_t N>
void copyArray(const double (&from)[N], std::array<double, N>& to) {
  for (std::size_t i = 0; i < N; ++i) to[i] = from[i];
}
template <std::size_t N>
void copyArray(const std::array<double, N>& from, double (&to)[N]) {
  for (std::size_t i = 0; i < N; ++i) to[i] = from[i];
}

}  // namespace

// ---- LbrArmPeer ----

struct LbrArmPeer::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> state_writer;
  std::optional<detail::Reader> command_reader;
  mutable std::mutex mutex;
  std::array<double, 7> command{};
  bool fresh = false;
  std::uint64_t received = 0;
  std::function<void(const std::array<double, 7>&)> callback;
};

LbrArmPeer::LbrArmPeer(std::shared_ptr<Domain> domain, const std::string& ns) : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->state_writer.emplace(transport.participant, &lbr_fri_idl_msg_dds__LBRState__desc, nsTopic(ns, "state"),
                              QosProfile::kRobot);
  Impl* impl = impl_.get();
  impl_->command_reader.emplace(
      transport.participant, &lbr_fri_idl_msg_dds__LBRJointPositionCommand__desc, nsTopic(ns, "command/joint_position"),
      QosProfile::kRobot, [impl](const void* sample, const dds_sample_info_t&) {
        const auto& msg = *static_cast<const detail::LbrCommandMsg*>(sample);
        std::array<double, 7> q;
        copyArray(msg.joint_position, q);
        std::function<void(const std::array<double, 7>&)> callback;
        {
          std::lock_guard lock(impl->mutex);
          impl->command = q;
          impl->fresh = true;
          ++impl->received;
          callback = impl->callback;
        }
        if (callback) callback(q);
      });
}

LbrArmPeer::~LbrArmPeer() { impl_->command_reader.reset(); }

void LbrArmPeer::publishState(const LbrStateSample& state) {
  detail::LbrStateMsg msg{};
  msg.sample_time = state.sample_time_s;
  msg.session_state = 4;        // COMMANDING_ACTIVE
  msg.connection_quality = 3;   // EXCELLENT
  msg.operation_mode = 0;
  msg.client_command_mode = 1;  // POSITION
  const detail::TimeMsg t = detail::toTimeMsg(state.stamp_s);
  msg.time_stamp_sec = static_cast<std::uint32_t>(t.sec);
  msg.time_stamp_nano_sec = t.nanosec;
  copyArray(state.measured_joint_position, msg.measured_joint_position);
  copyArray(state.commanded_joint_position, msg.commanded_joint_position);
  copyArray(state.external_torque, msg.external_torque);
  copyArray(state.ipo_joint_position, msg.ipo_joint_position);
  impl_->state_writer->write(&msg);
}

bool LbrArmPeer::takeCommand(std::array<double, 7>& q_command) {
  std::lock_guard lock(impl_->mutex);
  if (!impl_->fresh) return false;
  q_command = impl_->command;
  impl_->fresh = false;
  return true;
}

void LbrArmPeer::setCommandCallback(std::function<void(const std::array<double, 7>&)> callback) {
  std::lock_guard lock(impl_->mutex);
  impl_->callback = std::move(callback);
}

std::uint64_t LbrArmPeer::commandsReceived() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->received;
}

int LbrArmPeer::matchedPeers() const {
  return impl_->state_writer->matchedReaders() + impl_->command_reader->matchedWriters();
}

// ---- Ros2ControlPeer ----

struct Ros2ControlPeer::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> state_writer;
  std::optional<detail::Reader> command_reader;
  mutable std::mutex mutex;
  std::vector<double> command;
  bool fresh = false;
  std::uint64_t received = 0;
};

Ros2ControlPeer::Ros2ControlPeer(std::shared_ptr<Domain> domain, const std::string& ns)
    : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->state_writer.emplace(transport.participant, &sensor_msgs_msg_dds__JointState__desc,
                              nsTopic(ns, "joint_states"), QosProfile::kRobot);
  Impl* impl = impl_.get();
  impl_->command_reader.emplace(transport.participant, &std_msgs_msg_dds__Float64MultiArray__desc,
                                nsTopic(ns, "forward_position_controller/commands"), QosProfile::kRobot,
                                [impl](const void* sample, const dds_sample_info_t&) {
                                  const auto& msg = *static_cast<const detail::Float64MultiArrayMsg*>(sample);
                                  std::lock_guard lock(impl->mutex);
                                  impl->command.assign(msg.data._buffer, msg.data._buffer + msg.data._length);
                                  impl->fresh = true;
                                  ++impl->received;
                                });
}

Ros2ControlPeer::~Ros2ControlPeer() { impl_->command_reader.reset(); }

void Ros2ControlPeer::publishJointState(const std::vector<std::string>& names, const std::vector<double>& position,
                                        double stamp_s) {
  std::vector<char*> name_ptrs;
  for (const std::string& n : names) name_ptrs.push_back(text(n));
  const std::string frame_id;
  detail::JointStateMsg msg{};
  msg.header = header(stamp_s, frame_id);
  msg.name._length = msg.name._maximum = static_cast<std::uint32_t>(names.size());
  msg.name._buffer = name_ptrs.data();
  msg.position._length = msg.position._maximum = static_cast<std::uint32_t>(position.size());
  msg.position._buffer = const_cast<double*>(position.data());
  impl_->state_writer->write(&msg);
}

bool Ros2ControlPeer::takeCommand(std::vector<double>& q_command) {
  std::lock_guard lock(impl_->mutex);
  if (!impl_->fresh) return false;
  q_command = impl_->command;
  impl_->fresh = false;
  return true;
}

std::uint64_t Ros2ControlPeer::commandsReceived() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->received;
}

int Ros2ControlPeer::matchedPeers() const {
  return impl_->state_writer->matchedReaders() + impl_->command_reader->matchedWriters();
}

// ---- ImagePublisher ----

struct ImagePublisher::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> image_writer;
  std::optional<detail::Writer> info_writer;
};

ImagePublisher::ImagePublisher(std::shared_ptr<Domain> domain, const std::string& image_topic,
                               const std::string& camera_info_topic)
    : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  std::string info_topic = camera_info_topic;
  if (info_topic.empty()) {
    const std::size_t slash = image_topic.rfind('/');
    info_topic = slash == std::string::npos ? "camera_info" : image_topic.substr(0, slash + 1) + "camera_info";
  }
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->image_writer.emplace(transport.participant, &sensor_msgs_msg_dds__Image__desc, detail::rosTopic(image_topic),
                              QosProfile::kSensor);
  impl_->info_writer.emplace(transport.participant, &sensor_msgs_msg_dds__CameraInfo__desc,
                             detail::rosTopic(info_topic), QosProfile::kSensor);
}

ImagePublisher::~ImagePublisher() = default;

void ImagePublisher::publish(const cv::Mat& image, const std::string& encoding, double stamp_s,
                             const std::string& frame_id) {
  const cv::Mat pixels = image.isContinuous() ? image : image.clone();
  detail::ImageMsg msg{};
  msg.header = header(stamp_s, frame_id);
  msg.height = static_cast<std::uint32_t>(pixels.rows);
  msg.width = static_cast<std::uint32_t>(pixels.cols);
  msg.encoding = text(encoding);
  msg.is_bigendian = 0;
  msg.step = static_cast<std::uint32_t>(pixels.cols * pixels.elemSize());
  msg.data._length = msg.data._maximum = static_cast<std::uint32_t>(pixels.total() * pixels.elemSize());
  msg.data._buffer = const_cast<std::uint8_t*>(pixels.data);
  impl_->image_writer->write(&msg);
}

void ImagePublisher::publishCameraInfo(const vision::CameraModel& camera, double stamp_s, const std::string& frame_id) {
  double d[5];
  for (int i = 0; i < 5; ++i) d[i] = camera.D[i];
  detail::CameraInfoMsg msg{};
  msg.header = header(stamp_s, frame_id);
  msg.height = static_cast<std::uint32_t>(camera.height);
  msg.width = static_cast<std::uint32_t>(camera.width);
  msg.distortion_model = text(camera.distortion_model);
  msg.d._length = msg.d._maximum = 5;
  msg.d._buffer = d;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      msg.k[3 * r + c] = camera.K(r, c);
      msg.r[3 * r + c] = camera.R(r, c);
    }
    for (int c = 0; c < 4; ++c) msg.p[4 * r + c] = camera.P(r, c);
  }
  impl_->info_writer->write(&msg);
}

int ImagePublisher::matchedReaders() const { return impl_->image_writer->matchedReaders(); }

// ---- status ----

namespace {
ServoStatusSample fromMsg(const detail::ServoStatusMsg& msg) {
  ServoStatusSample s;
  s.stamp_s = detail::seconds(msg.header.stamp);
  s.state = msg.state ? msg.state : "";
  s.reason = msg.reason ? msg.reason : "";
  s.current_vertex = msg.current_vertex;
  s.target_vertex = msg.target_vertex;
  s.mpd_px = msg.mpd_px;
  s.rcm_deviation_m = msg.rcm_deviation_m;
  s.lambda = msg.lambda;
  copyArray(msg.task_error, s.task_error);
  s.time_s = msg.time_s;
  s.refused_joint_states = msg.refused_joint_states;
  s.refused_frames = msg.refused_frames;
  s.last_refusal = msg.last_refusal ? msg.last_refusal : "";
  return s;
}
}  // namespace

struct StatusPublisher::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> writer;
};

StatusPublisher::StatusPublisher(std::shared_ptr<Domain> domain, const std::string& topic)
    : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->writer.emplace(transport.participant, &pivot_msgs_msg_dds__ServoStatus__desc, detail::rosTopic(topic),
                        QosProfile::kStatus);
}

StatusPublisher::~StatusPublisher() = default;

void StatusPublisher::publish(const ServoStatusSample& s) {
  const std::string frame_id;
  detail::ServoStatusMsg msg{};
  msg.header = header(s.stamp_s, frame_id);
  msg.state = text(s.state);
  msg.reason = text(s.reason);
  msg.current_vertex = s.current_vertex;
  msg.target_vertex = s.target_vertex;
  msg.mpd_px = s.mpd_px;
  msg.rcm_deviation_m = s.rcm_deviation_m;
  msg.lambda = s.lambda;
  copyArray(s.task_error, msg.task_error);
  msg.time_s = s.time_s;
  msg.refused_joint_states = s.refused_joint_states;
  msg.refused_frames = s.refused_frames;
  msg.last_refusal = text(s.last_refusal);
  impl_->writer->write(&msg);
}

struct StatusSubscriber::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Reader> reader;
  mutable std::mutex mutex;
  ServoStatusSample latest;
  std::uint64_t received = 0;
};

StatusSubscriber::StatusSubscriber(std::shared_ptr<Domain> domain, const std::string& topic)
    : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  Impl* impl = impl_.get();
  impl_->reader.emplace(transport.participant, &pivot_msgs_msg_dds__ServoStatus__desc, detail::rosTopic(topic),
                        QosProfile::kStatus, [impl](const void* sample, const dds_sample_info_t&) {
                          ServoStatusSample s = fromMsg(*static_cast<const detail::ServoStatusMsg*>(sample));
                          std::lock_guard lock(impl->mutex);
                          impl->latest = std::move(s);
                          ++impl->received;
                        });
}

StatusSubscriber::~StatusSubscriber() { impl_->reader.reset(); }

bool StatusSubscriber::latest(ServoStatusSample& status) const {
  std::lock_guard lock(impl_->mutex);
  if (impl_->received == 0) return false;
  status = impl_->latest;
  return true;
}

std::uint64_t StatusSubscriber::received() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->received;
}

// ---- ground truth ----

namespace {
const std::string kGroundTruthTopic = "/pivot/sim/ground_truth";
}

struct GroundTruthPublisher::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> writer;
};

GroundTruthPublisher::GroundTruthPublisher(std::shared_ptr<Domain> domain) : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->writer.emplace(transport.participant, &pivot_msgs_msg_dds__SimGroundTruth__desc,
                        detail::rosTopic(kGroundTruthTopic), QosProfile::kStatus);
}

GroundTruthPublisher::~GroundTruthPublisher() = default;

void GroundTruthPublisher::publish(const GroundTruthSample& t) {
  const std::string frame_id = "world";
  detail::GroundTruthMsg msg{};
  msg.header = header(t.stamp_s, frame_id);
  msg.time_s = t.time_s;
  msg.q._length = msg.q._maximum = static_cast<std::uint32_t>(t.q.size());
  msg.q._buffer = const_cast<double*>(t.q.data());
  copyArray(t.camera_position, msg.camera_position);
  copyArray(t.camera_orientation, msg.camera_orientation);
  copyArray(t.phantom_position, msg.phantom_position);
  copyArray(t.phantom_orientation, msg.phantom_orientation);
  copyArray(t.trocar_position, msg.trocar_position);
  msg.rcm_deviation_m = t.rcm_deviation_m;
  msg.insertion_m = t.insertion_m;
  msg.wall_force_n = t.wall_force_n;
  copyArray(t.tissue_position, msg.tissue_position);
  copyArray(t.tissue_orientation, msg.tissue_orientation);
  impl_->writer->write(&msg);
}

struct GroundTruthSubscriber::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Reader> reader;
  mutable std::mutex mutex;
  GroundTruthSample latest;
  std::uint64_t received = 0;
};

GroundTruthSubscriber::GroundTruthSubscriber(std::shared_ptr<Domain> domain) : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  Impl* impl = impl_.get();
  impl_->reader.emplace(transport.participant, &pivot_msgs_msg_dds__SimGroundTruth__desc,
                        detail::rosTopic(kGroundTruthTopic), QosProfile::kStatus,
                        [impl](const void* sample, const dds_sample_info_t&) {
                          const auto& msg = *static_cast<const detail::GroundTruthMsg*>(sample);
                          GroundTruthSample t;
                          t.stamp_s = detail::seconds(msg.header.stamp);
                          t.time_s = msg.time_s;
                          t.q.assign(msg.q._buffer, msg.q._buffer + msg.q._length);
                          copyArray(msg.camera_position, t.camera_position);
                          copyArray(msg.camera_orientation, t.camera_orientation);
                          copyArray(msg.phantom_position, t.phantom_position);
                          copyArray(msg.phantom_orientation, t.phantom_orientation);
                          copyArray(msg.trocar_position, t.trocar_position);
                          t.rcm_deviation_m = msg.rcm_deviation_m;
                          t.insertion_m = msg.insertion_m;
                          t.wall_force_n = msg.wall_force_n;
                          copyArray(msg.tissue_position, t.tissue_position);
                          copyArray(msg.tissue_orientation, t.tissue_orientation);
                          std::lock_guard lock(impl->mutex);
                          impl->latest = std::move(t);
                          ++impl->received;
                        });
}

GroundTruthSubscriber::~GroundTruthSubscriber() { impl_->reader.reset(); }

bool GroundTruthSubscriber::latest(GroundTruthSample& truth) const {
  std::lock_guard lock(impl_->mutex);
  if (impl_->received == 0) return false;
  truth = impl_->latest;
  return true;
}

std::uint64_t GroundTruthSubscriber::received() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->received;
}

// ---- the ventilator's cycles ----

struct VentilatorPublisher::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> writer;
};

VentilatorPublisher::VentilatorPublisher(std::shared_ptr<Domain> domain, const std::string& topic)
    : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->writer.emplace(transport.participant, &pivot_msgs_msg_dds__VentilatorCycle__desc, detail::rosTopic(topic),
                        QosProfile::kStatus);
}

VentilatorPublisher::~VentilatorPublisher() = default;

void VentilatorPublisher::publish(const VentilatorCycleSample& c) {
  const std::string frame_id = "ventilator";
  detail::VentilatorCycleMsg msg{};
  msg.header = header(c.stamp_s, frame_id);
  msg.cycle_number = c.sequence;
  msg.period_s = c.period_s;
  msg.delay_s = c.delay_s;
  impl_->writer->write(&msg);
}

int VentilatorPublisher::matchedReaders() const { return impl_->writer->matchedReaders(); }

// ---- status from the servo session ----

ServoStatusSample statusFromFeedback(const servo::Feedback& feedback, double stamp_s) {
  ServoStatusSample s;
  s.stamp_s = stamp_s;
  s.state = servo::toString(feedback.state);
  s.reason = feedback.reason == servo::Reason::None ? "" : servo::toString(feedback.reason);
  s.current_vertex = feedback.current_vertex;
  s.target_vertex = feedback.target_vertex;
  s.mpd_px = feedback.mpd_px;
  s.rcm_deviation_m = feedback.rcm_deviation_m;
  s.lambda = feedback.lambda;
  for (int i = 0; i < 6; ++i) s.task_error[static_cast<std::size_t>(i)] = feedback.task_error[i];
  s.time_s = feedback.time_s;
  return s;
}

// ---- requests ----

struct RequestSubscriber::Impl {
  std::shared_ptr<Domain> domain;
  RequestHandlers handlers;
  std::optional<detail::Reader> capture, execute, stop, clear_fault;
};

RequestSubscriber::RequestSubscriber(std::shared_ptr<Domain> domain, RequestHandlers handlers, const std::string& prefix)
    : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  impl_->handlers = std::move(handlers);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  const RequestHandlers& h = impl_->handlers;
  auto empty = [&](std::optional<detail::Reader>& reader, const std::string& name, const std::function<void()>& f) {
    reader.emplace(transport.participant, &std_msgs_msg_dds__Empty__desc, detail::rosTopic(prefix + "/" + name),
                   QosProfile::kStatus, [&f](const void*, const dds_sample_info_t&) {
                     if (f) f();
                   });
  };
  empty(impl_->capture, "capture", h.capture);
  empty(impl_->stop, "stop", h.stop);
  empty(impl_->clear_fault, "clear_fault", h.clear_fault);
  impl_->execute.emplace(transport.participant, &std_msgs_msg_dds__Int32__desc, detail::rosTopic(prefix + "/execute"),
                         QosProfile::kStatus, [&h](const void* sample, const dds_sample_info_t&) {
                           if (h.execute) h.execute(static_cast<const detail::Int32Msg*>(sample)->data);
                         });
}

RequestSubscriber::~RequestSubscriber() {
  impl_->capture.reset();
  impl_->execute.reset();
  impl_->stop.reset();
  impl_->clear_fault.reset();
}

struct RequestPublisher::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> capture, execute, stop, clear_fault;
};

RequestPublisher::RequestPublisher(std::shared_ptr<Domain> domain, const std::string& prefix)
    : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  auto make = [&](std::optional<detail::Writer>& writer, const dds_topic_descriptor_t* type, const std::string& name) {
    writer.emplace(transport.participant, type, detail::rosTopic(prefix + "/" + name), QosProfile::kStatus);
  };
  make(impl_->capture, &std_msgs_msg_dds__Empty__desc, "capture");
  make(impl_->execute, &std_msgs_msg_dds__Int32__desc, "execute");
  make(impl_->stop, &std_msgs_msg_dds__Empty__desc, "stop");
  make(impl_->clear_fault, &std_msgs_msg_dds__Empty__desc, "clear_fault");
}

RequestPublisher::~RequestPublisher() = default;

void RequestPublisher::capture() {
  detail::EmptyMsg msg{0};
  impl_->capture->write(&msg);
}
void RequestPublisher::execute(int target) {
  detail::Int32Msg msg{target};
  impl_->execute->write(&msg);
}
void RequestPublisher::stop() {
  detail::EmptyMsg msg{0};
  impl_->stop->write(&msg);
}
void RequestPublisher::clearFault() {
  detail::EmptyMsg msg{0};
  impl_->clear_fault->write(&msg);
}
bool RequestPublisher::matched() const {
  return impl_->capture->matchedReaders() > 0 && impl_->execute->matchedReaders() > 0 &&
         impl_->stop->matchedReaders() > 0 && impl_->clear_fault->matchedReaders() > 0;
}

// ---- scene controls over DDS ----

namespace {
const std::string kActTopic = "/pivot/sim/act";
const std::string kActResultTopic = "/pivot/sim/act_result";
using ActMsg = pivot_msgs_msg_dds__SimAct_;
using ActResultMsg = pivot_msgs_msg_dds__SimActResult_;
}  // namespace

struct SimActServer::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> writer;
  std::optional<detail::Reader> reader;
  std::mutex mutex;
  struct Request {
    std::uint32_t id;
    std::string target, action;
  };
  std::vector<Request> queue;
};

SimActServer::SimActServer(std::shared_ptr<Domain> domain) : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->writer.emplace(transport.participant, &pivot_msgs_msg_dds__SimActResult__desc,
                        detail::rosTopic(kActResultTopic), QosProfile::kStatus);
  Impl* impl = impl_.get();
  impl_->reader.emplace(transport.participant, &pivot_msgs_msg_dds__SimAct__desc, detail::rosTopic(kActTopic),
                        QosProfile::kStatus, [impl](const void* sample, const dds_sample_info_t&) {
                          const auto& msg = *static_cast<const ActMsg*>(sample);
                          std::lock_guard lock(impl->mutex);
                          impl->queue.push_back({msg.id, msg.target ? msg.target : "", msg.action ? msg.action : ""});
                        });
}

SimActServer::~SimActServer() { impl_->reader.reset(); }

int SimActServer::poll(const Handler& handler) {
  std::vector<Impl::Request> requests;
  {
    std::lock_guard lock(impl_->mutex);
    requests.swap(impl_->queue);
  }
  for (const Impl::Request& r : requests) {
    const SimActResult result = handler(r.target, r.action);
    ActResultMsg msg{};
    msg.id = r.id;
    msg.error = text(result.error);
    msg.limit_position = result.limit_position;
    msg.limit_velocity = result.limit_velocity;
    msg.limit_rejected = result.limit_rejected;
    impl_->writer->write(&msg);
  }
  return static_cast<int>(requests.size());
}

struct SimActClient::Impl {
  std::shared_ptr<Domain> domain;
  std::optional<detail::Writer> writer;
  std::optional<detail::Reader> reader;
  std::mutex mutex;
  std::condition_variable answered;
  std::uint32_t next_id = 1;
  std::uint32_t answered_id = 0;
  SimActResult result;
  std::mutex request_mutex;  ///< one request at a time
};

SimActClient::SimActClient(std::shared_ptr<Domain> domain) : impl_(std::make_unique<Impl>()) {
  impl_->domain = std::move(domain);
  Domain::Impl& transport = impl_->domain->impl();
  std::lock_guard lock(transport.topics_mutex);
  impl_->writer.emplace(transport.participant, &pivot_msgs_msg_dds__SimAct__desc, detail::rosTopic(kActTopic),
                        QosProfile::kStatus);
  Impl* impl = impl_.get();
  impl_->reader.emplace(transport.participant, &pivot_msgs_msg_dds__SimActResult__desc,
                        detail::rosTopic(kActResultTopic), QosProfile::kStatus,
                        [impl](const void* sample, const dds_sample_info_t&) {
                          const auto& msg = *static_cast<const ActResultMsg*>(sample);
                          std::lock_guard lock(impl->mutex);
                          impl->answered_id = msg.id;
                          impl->result = {msg.error ? msg.error : "", msg.limit_position, msg.limit_velocity,
                                          msg.limit_rejected};
                          impl->answered.notify_all();
                        });
}

SimActClient::~SimActClient() { impl_->reader.reset(); }

SimActResult SimActClient::act(const std::string& target, const std::string& action, double timeout_s) {
  std::lock_guard request_lock(impl_->request_mutex);
  std::uint32_t id;
  {
    std::lock_guard lock(impl_->mutex);
    id = impl_->next_id++;
  }
  // Reliable: once matched, the request arrives; before, wait for the simulator's reader.
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (impl_->writer->matchedReaders() == 0 && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ActMsg msg{id, text(target), text(action)};
  impl_->writer->write(&msg);
  std::unique_lock lock(impl_->mutex);
  if (!impl_->answered.wait_until(lock, end, [&] { return impl_->answered_id == id; })) {
    throw DdsError("the simulator did not answer scene control " + target + " '" + action + "'");
  }
  return impl_->result;
}

}  // namespace pivot::dds
