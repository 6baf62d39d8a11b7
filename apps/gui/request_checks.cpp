// The GUI server's request checks (see request_checks.hpp).
#include "request_checks.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

namespace pivot::gui {
using nlohmann::json;

namespace {
std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}
/// a.b.c.d with each part 0–255, digits only.
bool isIpv4(const std::string& s) {
  int parts = 0;
  std::size_t at = 0;
  while (at <= s.size()) {
    const std::size_t dot = std::min(s.find('.', at), s.size());
    const std::string part = s.substr(at, dot - at);
    if (part.empty() || part.size() > 3 || !std::all_of(part.begin(), part.end(), ::isdigit) || std::stoi(part) > 255) return false;
    ++parts;
    at = dot + 1;
    if (dot == s.size()) break;
  }
  return parts == 4;
}
bool isIpv6(const std::string& s) {
  return !s.empty() && s.size() <= 45 && s.find(':') != std::string::npos &&
         std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isxdigit(c) || c == ':' || c == '.'; });
}
}  // namespace

bool hostAllowed(const std::string& host_header, const std::string& bind) {
  if (host_header.empty() || host_header.size() > 255) return false;
  std::string name;
  std::string rest;  // ":port" or ""
  if (host_header.front() == '[') {
    const auto close = host_header.find(']');
    if (close == std::string::npos) return false;
    name = host_header.substr(1, close - 1);
    if (!isIpv6(name)) return false;
    rest = host_header.substr(close + 1);
  } else {
    const auto colon = host_header.find(':');
    name = host_header.substr(0, colon);
    if (colon != std::string::npos) rest = host_header.substr(colon);
  }
  if (!rest.empty()) {
    const std::string port = rest.substr(1);
    if (rest.front() != ':' || port.empty() || port.size() > 5 || !std::all_of(port.begin(), port.end(), ::isdigit)) {
      return false;  // also a bare IPv6 address, which is not a Host
    }
  }
  name = lower(name);
  if (name.empty()) return false;
  const std::string bound = lower(bind);
  if (name == "localhost" || name == "::1" || (isIpv4(name) && name.rfind("127.", 0) == 0)) return true;
  if (name == bound) return true;
  if (bound == "0.0.0.0" || bound == "::") return isIpv4(name) || isIpv6(name);
  return false;
}

bool constantTimeEquals(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

std::map<std::string, std::string> parseQuery(const std::string& query) {
  auto decode = [](const std::string& s) {
    std::string out;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (s[i] == '+') {
        out += ' ';
      } else if (s[i] == '%' && i + 2 < s.size() &&
                 std::isxdigit(static_cast<unsigned char>(s[i + 1])) && std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
        out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
        i += 2;
      } else {
        out += s[i];
      }
    }
    return out;
  };
  std::map<std::string, std::string> result;
  std::size_t at = 0;
  while (at <= query.size()) {
    const std::size_t amp = std::min(query.find('&', at), query.size());
    const std::string pair = query.substr(at, amp - at);
    if (!pair.empty()) {
      const auto eq = pair.find('=');
      result.emplace(decode(pair.substr(0, eq)), eq == std::string::npos ? "" : decode(pair.substr(eq + 1)));
    }
    if (amp == query.size()) break;
    at = amp + 1;
  }
  return result;
}

std::string unknownField(const json& body, std::initializer_list<const char*> allowed) {
  if (!body.is_object()) return {};
  for (const auto& [key, value] : body.items()) {
    if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return key == a; })) return key;
  }
  return {};
}

std::optional<Reply> parseTwist(const json& body, std::initializer_list<const char*> allowed, std::array<double, 6>& twist) {
  if (!body.is_object()) return Reply::refused(400, "bad_json", "the body must be a JSON object");
  if (const auto key = unknownField(body, allowed); !key.empty()) {
    return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
  }
  const auto it = body.find("twist");
  if (it == body.end() || !it->is_array() || it->size() != 6) {
    return Reply::refused(400, "bad_twist", "twist must be [v_x, v_y, v_z, w_x, w_y, w_z] (m/s, rad/s)");
  }
  for (std::size_t i = 0; i < 6; ++i) {
    const json& x = (*it)[i];
    const double limit = i < 3 ? kMaxLinear : kMaxAngular;
    if (!x.is_number() || !std::isfinite(x.get<double>()) || std::abs(x.get<double>()) > limit) {
      return Reply::refused(400, "bad_twist",
                            "twist components must be finite numbers within ±" + std::to_string(limit) + (i < 3 ? " m/s" : " rad/s"));
    }
    twist[i] = x.get<double>();
  }
  return std::nullopt;
}

std::optional<long long> integerIn(const json& value, long long lo, long long hi) {
  if (value.is_number_unsigned()) {
    const auto v = value.get<std::uint64_t>();
    if (v > static_cast<std::uint64_t>(std::numeric_limits<long long>::max())) return std::nullopt;
    const auto s = static_cast<long long>(v);
    if (s < lo || s > hi) return std::nullopt;
    return s;
  }
  if (value.is_number_integer()) {
    const auto v = value.get<std::int64_t>();
    if (v < lo || v > hi) return std::nullopt;
    return static_cast<long long>(v);
  }
  return std::nullopt;
}

std::optional<int> parseViewId(const std::string& file) {
  const auto dot = file.find('.');
  if (dot == std::string::npos || dot == 0 || dot > 6 || file.substr(dot) != ".png") return std::nullopt;
  const std::string digits = file.substr(0, dot);
  if (!std::all_of(digits.begin(), digits.end(), ::isdigit)) return std::nullopt;
  return std::stoi(digits);
}

bool isPlainFileName(const std::string& name) {
  const auto dot = name.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == name.size() || name.size() > 128) return false;
  auto stem_char = [](unsigned char c) { return std::isalnum(c) || c == '_' || c == '-'; };
  auto ext_char = [](unsigned char c) { return std::isalnum(c) || c == '.'; };
  if (!std::all_of(name.begin(), name.begin() + static_cast<long>(dot), stem_char)) return false;
  if (!std::all_of(name.begin() + static_cast<long>(dot) + 1, name.end(), ext_char)) return false;
  return name.find("..") == std::string::npos;
}

}  // namespace pivot::gui
