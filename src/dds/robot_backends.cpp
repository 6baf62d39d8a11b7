#include <pivot/dds/robot_backends.hpp>

#include "domain_impl.hpp"
#include "messages.hpp"

#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <unordered_map>

namespace pivot::dds {
namespace {

using detail::QosProfile;

std::string topicIn(const std::string& ns, const std::string& name) {
  return detail::rosTopic(ns.empty() ? "/" + name : "/" + ns + "/" + name);
}

std::string withoutSlashes(std::string ns) {
  while (!ns.empty() && ns.front() == '/') ns.erase(ns.begin());
  while (!ns.empty() && ns.back() == '/') ns.pop_back();
  return ns;
}

runtime::JointLimits portLimits(const robot::RobotModel& model) {
  runtime::JointLimits limits;
  limits.position_lower = model.positionLower();
  limits.position_upper = model.positionUpper();
  limits.velocity = model.velocityLimit();
  return limits;
}

/// What both robot backends share: the latest state, the guard, the counters.
class RobotBase : public DdsRobot {
 public:
  RobotBase(std::shared_ptr<Domain> domain, const robot::RobotModel& model,
            std::shared_ptr<const runtime::Clock> clock, const RobotBackendOptions& options, std::string name)
      : domain_(std::move(domain)),
        clock_(std::move(clock)),
        options_(options),
        name_(std::move(name)),
        joint_names_(model.jointNames()),
        limits_(portLimits(model)),
        guard_(guardLimits(model), options.velocity_margin),
        sample_time_s_(options.default_period_s) {
    if (!clock_) throw std::invalid_argument(name_ + ": no clock");
  }

  std::string name() const override { return name_; }
  int dof() const override { return static_cast<int>(joint_names_.size()); }
  const std::vector<std::string>& jointNames() const override { return joint_names_; }
  const runtime::JointLimits& limits() const override { return limits_; }
  double period() const override {
    std::lock_guard lock(mutex_);
    return sample_time_s_;
  }

  bool latestJointState(runtime::JointState& state) override {
    std::lock_guard lock(mutex_);
    if (!have_state_) return false;
    state = state_;
    return true;
  }

  bool commandJointPositions(const runtime::JointVector& q_command) override {
    GuardResult result;
    {
      std::lock_guard lock(mutex_);
      if (have_state_ &&
          detail::steadySeconds() - last_state_steady_s_ > options_.stale_state_periods * sample_time_s_) {
        ++stats_.commands_refused;
        stats_.last_command_refusal = "stale state (none for " + std::to_string(options_.stale_state_periods) +
                                      " periods)";
        return false;
      }
      result = have_state_ ? guard_.apply(q_command, state_.position, sample_time_s_, q_publish_)
                           : GuardResult::kNoState;
      if (!published(result)) {
        ++stats_.commands_refused;
        stats_.last_command_refusal = toString(result);
        return false;
      }
      if (result == GuardResult::kScaled) ++stats_.commands_scaled;
      q_sent_ = q_publish_;
    }
    try {
      publish(q_sent_);
    } catch (const DdsError& e) {
      std::lock_guard lock(mutex_);
      ++stats_.commands_refused;
      stats_.last_command_refusal = e.what();
      return false;
    }
    std::lock_guard lock(mutex_);
    ++stats_.commands_published;
    return true;
  }

  RobotBackendStats stats() const override {
    std::lock_guard lock(mutex_);
    RobotBackendStats s = stats_;
    s.last_state_age_s = have_state_ ? detail::steadySeconds() - last_state_steady_s_ : -1.0;
    return s;
  }

  bool waitForFirstState(double timeout_s) override {
    std::unique_lock lock(mutex_);
    return first_state_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return have_state_; });
  }

  bool waitForNewState(std::uint64_t after_sequence, double timeout_s) override {
    std::unique_lock lock(mutex_);
    return new_state_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                               [&] { return have_state_ && state_.sequence > after_sequence; });
  }

  CommandGuard guard() const override { return guard_; }

 protected:
  /// Publishes a guarded command (only from commandJointPositions, one thread).
  virtual void publish(const runtime::JointVector& q) = 0;

  void refuse(std::uint64_t RobotBackendStats::*counter, std::string reason) {
    std::lock_guard lock(mutex_);
    ++(stats_.*counter);
    ++stats_.states_refused;
    stats_.last_refusal = std::move(reason);
  }

  /// Checks the time of a new state (per publisher: a restarted robot process starts a new time base)
  /// and stores it. q must already be finite and of the right size.
  void accept(double stamp_s, std::uint64_t publisher, const runtime::JointVector& q,
              const runtime::JointVector* external_torque, double sample_time_s) {
    std::lock_guard lock(mutex_);
    if (have_state_ && publisher == publisher_ && stamp_s < last_stamp_s_) {
      ++stats_.refused_time_backwards;
      ++stats_.states_refused;
      stats_.last_refusal = "time stamp went backwards by " + std::to_string(last_stamp_s_ - stamp_s) + " s";
      return;
    }
    const double dt = have_state_ && publisher == publisher_ ? stamp_s - last_stamp_s_ : 0.0;
    if (dt > 0.0) {
      state_.velocity = (q - state_.position) / dt;
    } else {
      state_.velocity.setZero(q.size());
    }
    state_.position = q;
    if (external_torque != nullptr) {
      state_.external_torque = *external_torque;
    } else {
      state_.external_torque.resize(0);
    }
    state_.time_s = clock_->now();
    state_.sequence += 1;
    state_.valid = true;
    if (sample_time_s > 0.0) sample_time_s_ = sample_time_s;
    last_stamp_s_ = stamp_s;
    publisher_ = publisher;
    last_state_steady_s_ = detail::steadySeconds();
    ++stats_.states_received;
    const bool first = !have_state_;
    have_state_ = true;
    if (first) first_state_.notify_all();
    new_state_.notify_all();
  }

  Domain::Impl& transport() { return domain_->impl(); }

  std::shared_ptr<Domain> domain_;
  std::shared_ptr<const runtime::Clock> clock_;
  RobotBackendOptions options_;

 private:
  std::string name_;
  std::vector<std::string> joint_names_;
  runtime::JointLimits limits_;
  CommandGuard guard_;

  mutable std::mutex mutex_;
  std::condition_variable first_state_, new_state_;
  bool have_state_ = false;
  runtime::JointState state_;
  double sample_time_s_;
  double last_stamp_s_ = 0.0;
  std::uint64_t publisher_ = 0;
  double last_state_steady_s_ = 0.0;
  RobotBackendStats stats_;
  runtime::JointVector q_publish_, q_sent_;
};

class LbrRobot final : public RobotBase {
 public:
  LbrRobot(std::shared_ptr<Domain> domain, const robot::RobotModel& model, std::shared_ptr<const runtime::Clock> clock,
           const RobotBackendOptions& options)
      : RobotBase(std::move(domain), model, std::move(clock), options, "lbr:" + withoutSlashes(options.ns)) {
    if (model.nq() != detail::kLbrJoints) {
      throw std::invalid_argument("lbr: the LBR has 7 joints, the URDF's chain has " + std::to_string(model.nq()));
    }
    const std::string ns = withoutSlashes(options.ns);
    std::lock_guard lock(transport().topics_mutex);
    writer_.emplace(transport().participant, &lbr_fri_idl_msg_dds__LBRJointPositionCommand__desc,
                    topicIn(ns, "command/joint_position"), QosProfile::kRobot);
    reader_.emplace(transport().participant, &lbr_fri_idl_msg_dds__LBRState__desc, topicIn(ns, "state"),
                    QosProfile::kRobot, [this](const void* sample, const dds_sample_info_t& info) {
                      onState(*static_cast<const detail::LbrStateMsg*>(sample), info);
                    });
  }
  ~LbrRobot() override { reader_.reset(); }

 private:
  void onState(const detail::LbrStateMsg& msg, const dds_sample_info_t& info) {
    runtime::JointVector q(detail::kLbrJoints), tau(detail::kLbrJoints);
    for (int j = 0; j < detail::kLbrJoints; ++j) {
      q[j] = msg.measured_joint_position[j];
      tau[j] = msg.external_torque[j];
    }
    if (!q.allFinite() || !std::isfinite(msg.sample_time) || msg.sample_time <= 0.0) {
      refuse(&RobotBackendStats::refused_non_finite, "state with a non-finite joint position or sample time");
      return;
    }
    if (!tau.allFinite()) tau.setZero();
    const double stamp = static_cast<double>(msg.time_stamp_sec) + 1e-9 * static_cast<double>(msg.time_stamp_nano_sec);
    accept(stamp, info.publication_handle, q, &tau, msg.sample_time);
  }

  void publish(const runtime::JointVector& q) override {
    detail::LbrCommandMsg msg{};
    for (int j = 0; j < detail::kLbrJoints; ++j) msg.joint_position[j] = q[j];
    writer_->write(&msg);
  }

  std::optional<detail::Writer> writer_;
  std::optional<detail::Reader> reader_;
};

class Ros2ControlRobot final : public RobotBase {
 public:
  Ros2ControlRobot(std::shared_ptr<Domain> domain, const robot::RobotModel& model,
                   std::shared_ptr<const runtime::Clock> clock, const RobotBackendOptions& options)
      : RobotBase(std::move(domain), model, std::move(clock), options, "ros2-control:" + withoutSlashes(options.ns)) {
    const std::string ns = withoutSlashes(options.ns);
    for (std::size_t j = 0; j < model.jointNames().size(); ++j) urdf_index_[model.jointNames()[j]] = static_cast<int>(j);
    std::lock_guard lock(transport().topics_mutex);
    writer_.emplace(transport().participant, &std_msgs_msg_dds__Float64MultiArray__desc,
                    topicIn(ns, "forward_position_controller/commands"), QosProfile::kRobot);
    reader_.emplace(transport().participant, &sensor_msgs_msg_dds__JointState__desc, topicIn(ns, "joint_states"),
                    QosProfile::kRobot, [this](const void* sample, const dds_sample_info_t& info) {
                      onState(*static_cast<const detail::JointStateMsg*>(sample), info);
                    });
  }
  ~Ros2ControlRobot() override { reader_.reset(); }

 private:
  void onState(const detail::JointStateMsg& msg, const dds_sample_info_t& info) {
    const std::size_t n_msg = msg.name._length;
    if (msg.position._length != n_msg || (msg.velocity._length != 0 && msg.velocity._length != n_msg) ||
        (msg.effort._length != 0 && msg.effort._length != n_msg)) {
      refuse(&RobotBackendStats::refused_wrong_length,
             "joint_states with " + std::to_string(n_msg) + " names but " + std::to_string(msg.position._length) +
                 " positions");
      return;
    }
    runtime::JointVector q(dof());
    int found = 0;
    std::vector<bool> seen(static_cast<std::size_t>(dof()), false);
    for (std::size_t i = 0; i < n_msg; ++i) {
      const char* name = msg.name._buffer[i];
      const auto it = urdf_index_.find(name == nullptr ? std::string() : std::string(name));
      if (it == urdf_index_.end()) continue;  // other joints on the same topic (grippers, …)
      if (!seen[static_cast<std::size_t>(it->second)]) ++found;
      seen[static_cast<std::size_t>(it->second)] = true;
      q[it->second] = msg.position._buffer[i];
    }
    if (found != dof()) {
      std::string missing;
      for (int j = 0; j < dof(); ++j) {
        if (!seen[static_cast<std::size_t>(j)]) missing += (missing.empty() ? "" : ", ") + jointNames()[static_cast<std::size_t>(j)];
      }
      refuse(&RobotBackendStats::refused_joint_names, "joint_states lacks the URDF's joints " + missing);
      return;
    }
    if (!q.allFinite()) {
      refuse(&RobotBackendStats::refused_non_finite, "joint_states with a non-finite position");
      return;
    }
    accept(detail::seconds(msg.header.stamp), info.publication_handle, q, nullptr, 0.0);
  }

  void publish(const runtime::JointVector& q) override {
    double data[robot::kMaxJoints];
    for (int j = 0; j < dof(); ++j) data[j] = q[j];
    detail::Float64MultiArrayMsg msg{};
    msg.layout.dim._length = 0;
    msg.layout.dim._maximum = 0;
    msg.layout.dim._buffer = nullptr;
    msg.layout.data_offset = 0;
    msg.data._length = static_cast<std::uint32_t>(dof());
    msg.data._maximum = static_cast<std::uint32_t>(dof());
    msg.data._buffer = data;
    msg.data._release = false;
    writer_->write(&msg);
  }

  std::unordered_map<std::string, int> urdf_index_;
  std::optional<detail::Writer> writer_;
  std::optional<detail::Reader> reader_;
};

}  // namespace

GuardLimits guardLimits(const robot::RobotModel& model) {
  GuardLimits limits;
  limits.position_lower = model.positionLower();
  limits.position_upper = model.positionUpper();
  limits.velocity = model.velocityLimit();
  return limits;
}

std::unique_ptr<DdsRobot> makeLbrRobot(std::shared_ptr<Domain> domain, const robot::RobotModel& model,
                                       std::shared_ptr<const runtime::Clock> clock, const RobotBackendOptions& options) {
  return std::make_unique<LbrRobot>(std::move(domain), model, std::move(clock), options);
}

std::unique_ptr<DdsRobot> makeRos2ControlRobot(std::shared_ptr<Domain> domain, const robot::RobotModel& model,
                                               std::shared_ptr<const runtime::Clock> clock,
                                               RobotBackendOptions options) {
  return std::make_unique<Ros2ControlRobot>(std::move(domain), model, std::move(clock), options);
}

}  // namespace pivot::dds
