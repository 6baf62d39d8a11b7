#include <pivot/dds/ventilator_backend.hpp>

#include "domain_impl.hpp"
#include "messages.hpp"

#include <cmath>
#include <mutex>
#include <optional>
#include <stdexcept>

namespace pivot::dds {
namespace {

using detail::QosProfile;

class Ros2Ventilator final : public DdsVentilator {
 public:
  Ros2Ventilator(std::shared_ptr<Domain> domain, const std::string& topic, std::shared_ptr<const runtime::Clock> clock)
      : domain_(std::move(domain)), clock_(std::move(clock)), topic_(topic) {
    if (!clock_) throw std::invalid_argument("ros2 ventilator: no clock");
    Domain::Impl& transport = domain_->impl();
    std::lock_guard lock(transport.topics_mutex);
    reader_.emplace(transport.participant, &pivot_msgs_msg_dds__VentilatorCycle__desc, detail::rosTopic(topic),
                    QosProfile::kStatus, [this](const void* sample, const dds_sample_info_t&) {
                      onCycle(*static_cast<const detail::VentilatorCycleMsg*>(sample));
                    });
  }
  ~Ros2Ventilator() override { reader_.reset(); }

  std::string name() const override { return "ros2:" + topic_; }

  bool latestSync(servo::VentilatorSync& sync) override {
    std::lock_guard lock(mutex_);
    if (stats_.cycles_received == 0) return false;
    sync = sync_;
    return true;
  }

  VentilatorBackendStats stats() const override {
    std::lock_guard lock(mutex_);
    return stats_;
  }

 private:
  void onCycle(const detail::VentilatorCycleMsg& msg) {
    const double arrival = clock_->now();
    std::lock_guard lock(mutex_);
    std::string why;
    if (!std::isfinite(msg.period_s) || !(msg.period_s > 0.0) || msg.period_s > 60.0) {
      why = "period " + std::to_string(msg.period_s) + " s outside (0, 60]";
    } else if (!std::isfinite(msg.delay_s) || msg.delay_s < 0.0 || msg.delay_s >= msg.period_s) {
      why = "delay " + std::to_string(msg.delay_s) + " s outside [0, period)";
    } else if (stats_.cycles_received > 0 && msg.cycle_number <= sync_.sequence) {
      why = "sequence " + std::to_string(msg.cycle_number) + " after " + std::to_string(sync_.sequence);
    }
    if (!why.empty()) {
      ++stats_.cycles_refused;
      stats_.last_refusal = why;
      return;
    }
    sync_ = servo::VentilatorSync{arrival - msg.delay_s, msg.period_s, msg.cycle_number, true};
    ++stats_.cycles_received;
  }

  std::shared_ptr<Domain> domain_;
  std::shared_ptr<const runtime::Clock> clock_;
  std::string topic_;
  mutable std::mutex mutex_;
  servo::VentilatorSync sync_;
  VentilatorBackendStats stats_;
  std::optional<detail::Reader> reader_;
};

}  // namespace

std::unique_ptr<DdsVentilator> makeRos2Ventilator(std::shared_ptr<Domain> domain, const std::string& topic,
                                                  std::shared_ptr<const runtime::Clock> clock) {
  return std::make_unique<Ros2Ventilator>(std::move(domain), topic, std::move(clock));
}

}  // namespace pivot::dds
