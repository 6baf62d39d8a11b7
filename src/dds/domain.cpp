#include "domain_impl.hpp"

#include <cstdlib>

namespace pivot::dds {

int domainIdFromEnvironment() {
  const char* text = std::getenv("ROS_DOMAIN_ID");
  if (text == nullptr || *text == '\0') return 0;
  char* end = nullptr;
  const long id = std::strtol(text, &end, 10);
  if (*end != '\0' || id < 0 || id > 232) {
    throw DdsError(std::string("ROS_DOMAIN_ID='") + text + "' is not a domain id 0…232");
  }
  return static_cast<int>(id);
}

Domain::Domain(int domain_id) : impl_(std::make_unique<Impl>(domain_id)) {}

Domain::~Domain() = default;

int Domain::id() const { return impl_->participant.domainId(); }

}  // namespace pivot::dds
