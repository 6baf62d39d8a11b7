#pragma once
/// @file
/// Ventilator backend ros2[:TOPIC] (runtime::VentilatorPort): pivot_msgs/VentilatorCycle on rt/TOPIC (default
/// /pivot/ventilator), one message per breath from a bridge to the ventilator's trigger output (or from `pivot
/// sim-serve`). Each accepted cycle's onset is put on the runtime's clock as (arrival − delay_s), so the sender
/// and pivot share no clock; the header stamp is not used. A cycle with a period that is not finite or outside
/// (0, 60] s, a delay that is negative, not finite or not shorter than the period, or a sequence that does not
/// increase, is refused and counted (stats(), with the reason); the last accepted cycle stays. Without cycles
/// the port reports none and the servo's breathing compensation stays off (docs/method.md
/// §respiratory-compensation).

#include <pivot/dds/domain.hpp>
#include <pivot/runtime/ports.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace pivot::dds {

inline constexpr const char* kVentilatorTopic = "/pivot/ventilator";

struct VentilatorBackendStats {
  std::uint64_t cycles_received = 0;  ///< accepted
  std::uint64_t cycles_refused = 0;
  std::string last_refusal;
};

class DdsVentilator : public runtime::VentilatorPort {
 public:
  virtual VentilatorBackendStats stats() const = 0;
};

/// @param topic ROS name, e.g. "/pivot/ventilator"
/// @throws DdsError, std::invalid_argument without a clock
std::unique_ptr<DdsVentilator> makeRos2Ventilator(std::shared_ptr<Domain> domain, const std::string& topic,
                                                  std::shared_ptr<const runtime::Clock> clock);

}  // namespace pivot::dds
