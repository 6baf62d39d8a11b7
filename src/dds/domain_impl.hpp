#pragma once
// Internal: what a Domain holds.
#include "transport.hpp"

#include <pivot/dds/domain.hpp>

#include <mutex>

namespace pivot::dds {

struct Domain::Impl {
  explicit Impl(int domain_id) : participant(domain_id) {}
  detail::Participant participant;
  std::mutex topics_mutex;  ///< Participant::topic is not thread-safe; entity creation takes this
};

}  // namespace pivot::dds
