#pragma once
/// @file
/// The GUI server's request checks as pure functions (unit-tested and fuzzed on their own): the Host
/// header, query strings, JSON field lists, twists, integer ranges, file names of the page.

#include "backend.hpp"

#include <nlohmann/json.hpp>

#include <array>
#include <initializer_list>
#include <map>
#include <optional>
#include <string>

namespace pivot::gui {

/// A twist beyond these is a malformed request, not a fast one.
inline constexpr double kMaxLinear = 0.05;   ///< m/s
inline constexpr double kMaxAngular = 0.5;   ///< rad/s
inline constexpr long long kMaxVertexId = 1'000'000;
inline constexpr long long kMaxInstrumentIndex = 15;

/// Whether a Host header names this server: a loopback name (localhost, 127.x.y.z, [::1]), the bound
/// address, or any IP literal when bound to a wildcard address (0.0.0.0, ::). Any port. A DNS name other
/// than localhost — what a DNS-rebinding page sends — and an empty or malformed Host are refused.
bool hostAllowed(const std::string& host, const std::string& bind);
bool constantTimeEquals(const std::string& a, const std::string& b);
/// "a=1&b=x%20y" → {a: "1", b: "x y"}; malformed escapes are kept as they are; the first value wins.
std::map<std::string, std::string> parseQuery(const std::string& query);
/// The first key of @p body that is not in @p allowed, or "".
std::string unknownField(const nlohmann::json& body, std::initializer_list<const char*> allowed);
/// Reads body["twist"] (6 finite numbers within ±kMaxLinear m/s, ±kMaxAngular rad/s) into @p twist;
/// the refusal (400) when the body is malformed or carries a field outside @p allowed.
std::optional<Reply> parseTwist(const nlohmann::json& body, std::initializer_list<const char*> allowed,
                                std::array<double, 6>& twist);
/// The value of an integer JSON number when it lies in [lo, hi] (no wrap-around: 4294967296 and
/// 2^64 − 1 are out of range, not 0 and −1); nullopt otherwise, or for a non-integer.
std::optional<long long> integerIn(const nlohmann::json& value, long long lo, long long hi);
/// "12.png" → 12 (1–6 digits); nullopt otherwise.
std::optional<int> parseViewId(const std::string& file);
/// [A-Za-z0-9_-]+ "." [A-Za-z0-9]+ : no separators, no dot files, no "..".
bool isPlainFileName(const std::string& name);

}  // namespace pivot::gui
