#pragma once
// A table of named parameters: where each one lives in a struct and its valid range. Loading YAML,
// `section.key=value` overrides and printing all go through one table, so a parameter is named once.
// Private to pivot's libraries (not installed): the simulator's conditions and the servo's parameters.

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace pivot::detail {

/// A fixed-size vector of doubles (an Eigen vector's storage): "a,b,c" on the command line, a sequence in YAML.
struct VectorRef {
  double* data = nullptr;
  int size = 0;
};

/// One parameter: its section ("" for the top level), key, storage and valid range (numbers, each element
/// of a vector). A string field with @c choices accepts only those values.
struct ParamField {
  std::string section;
  std::string key;
  std::variant<double*, int*, bool*, std::string*, std::uint64_t*, VectorRef> value;
  double lower = 0.0;
  double upper = std::numeric_limits<double>::infinity();
  std::vector<std::string> choices = {};
};

/// A bad name or value; the message names the parameter (callers add their own prefix).
class ParamError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline std::string fullName(const ParamField& f) { return f.section.empty() ? f.key : f.section + "." + f.key; }

inline ParamField* findField(std::vector<ParamField>& table, const std::string& section, const std::string& key) {
  for (auto& f : table)
    if (f.section == section && f.key == key) return &f;
  return nullptr;
}

inline double parseNumber(const std::string& name, const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  while (used < text.size() && std::isspace(static_cast<unsigned char>(text[used]))) ++used;
  if (text.empty() || used != text.size() || !std::isfinite(v)) {
    throw ParamError(name + " = '" + text + "' is not a number");
  }
  return v;
}

inline std::string numberText(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

/// Parses @p text into the field, checking its range. A vector takes comma-separated values, all of them.
inline void assignField(const ParamField& f, const std::string& text) {
  const std::string name = fullName(f);
  auto ranged = [&](double v, const std::string& shown) {
    if (v < f.lower || v > f.upper) {
      std::ostringstream msg;
      msg << name << " = " << shown << " is outside [" << f.lower << ", " << f.upper << "]";
      throw ParamError(msg.str());
    }
    return v;
  };
  std::visit(
      [&](auto target) {
        using T = std::remove_pointer_t<decltype(target)>;
        if constexpr (std::is_same_v<T, double>) {
          *target = ranged(parseNumber(name, text), text);
        } else if constexpr (std::is_same_v<T, int>) {
          const double v = ranged(parseNumber(name, text), text);
          if (v != std::floor(v)) throw ParamError(name + " must be an integer");
          *target = static_cast<int>(v);
        } else if constexpr (std::is_same_v<T, std::uint64_t>) {
          const double v = parseNumber(name, text);
          if (v < 0 || v != std::floor(v) || v > 9.0e15) throw ParamError(name + " must be a non-negative integer");
          *target = static_cast<std::uint64_t>(v);
        } else if constexpr (std::is_same_v<T, bool>) {
          if (text == "true" || text == "1" || text == "on") {
            *target = true;
          } else if (text == "false" || text == "0" || text == "off") {
            *target = false;
          } else {
            throw ParamError(name + " = '" + text + "' is not true/false");
          }
        } else if constexpr (std::is_same_v<T, std::string>) {
          if (!f.choices.empty()) {
            std::string known;
            bool ok = false;
            for (const auto& c : f.choices) {
              ok = ok || c == text;
              known += (known.empty() ? "" : ", ") + c;
            }
            if (!ok) throw ParamError(name + " = '" + text + "' is not one of " + known);
          }
          *target = text;
        } else {
          std::vector<double> values;
          std::size_t start = 0;
          while (true) {
            const std::size_t comma = text.find(',', start);
            const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
            values.push_back(ranged(parseNumber(name, item), item));
            if (comma == std::string::npos) break;
            start = comma + 1;
          }
          if (static_cast<int>(values.size()) != target.size) {
            throw ParamError(name + " needs " + std::to_string(target.size) + " values, got " + std::to_string(values.size()));
          }
          for (int i = 0; i < target.size; ++i) target.data[i] = values[static_cast<std::size_t>(i)];
        }
      },
      f.value);
}

/// The field's value as YAML text.
inline std::string fieldText(const ParamField& f) {
  return std::visit(
      [](auto v) -> std::string {
        using T = std::remove_pointer_t<decltype(v)>;
        if constexpr (std::is_same_v<T, bool>) {
          return *v ? "true" : "false";
        } else if constexpr (std::is_same_v<T, std::string>) {
          return "\"" + *v + "\"";
        } else if constexpr (std::is_same_v<T, double>) {
          return numberText(*v);
        } else if constexpr (std::is_same_v<T, VectorRef>) {
          std::string s = "[";
          for (int i = 0; i < v.size; ++i) s += (i ? ", " : "") + numberText(v.data[i]);
          return s + "]";
        } else {
          return std::to_string(*v);
        }
      },
      f.value);
}

/// Parses @p yaml_text, a map of `key: value` and `section: {key: value}`, into the table's storage (empty text
/// changes nothing). What a field takes: a scalar, or for a vector a sequence of scalars.
inline void applyYaml(std::vector<ParamField>& table, const std::string& yaml_text, const std::string& sections_hint) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ParamError(std::string("not valid YAML: ") + e.what());
  }
  if (root.IsNull()) return;
  if (!root.IsMap()) throw ParamError("the YAML must be a map (" + sections_hint + ")");
  auto text = [](const ParamField& f, const YAML::Node& node) {
    const std::string name = fullName(f);
    if (std::holds_alternative<VectorRef>(f.value) && node.IsSequence()) {
      std::string joined;
      for (const auto& item : node) {
        if (!item.IsScalar()) throw ParamError(name + " must be a sequence of numbers");
        joined += (joined.empty() ? "" : ",") + item.Scalar();
      }
      return joined;
    }
    if (!node.IsScalar()) throw ParamError(name + " must be a single value");
    return node.Scalar();
  };
  for (const auto& entry : root) {
    const std::string key = entry.first.as<std::string>();
    if (entry.second.IsMap()) {
      for (const auto& sub : entry.second) {
        const std::string field = sub.first.as<std::string>();
        const ParamField* f = findField(table, key, field);
        if (!f) throw ParamError("unknown field '" + key + "." + field + "'");
        assignField(*f, text(*f, sub.second));
      }
    } else {
      const ParamField* f = findField(table, "", key);
      if (!f) throw ParamError("unknown field or section '" + key + "'");
      assignField(*f, text(*f, entry.second));
    }
  }
}

/// Applies one `section.key=value` (or `key=value` at the top level).
inline void applyOverride(std::vector<ParamField>& table, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos) throw ParamError("override '" + assignment + "' is not field=value");
  const std::string name = assignment.substr(0, eq), value = assignment.substr(eq + 1);
  const auto dot = name.find('.');
  const std::string section = dot == std::string::npos ? "" : name.substr(0, dot);
  const std::string key = dot == std::string::npos ? name : name.substr(dot + 1);
  const ParamField* f = findField(table, section, key);
  if (!f) throw ParamError("unknown field '" + name + "'");
  assignField(*f, value);
}

/// The table as YAML, one section after the other, in table order.
inline std::string tableYaml(const std::vector<ParamField>& table) {
  std::ostringstream out;
  std::string section;
  for (const auto& f : table) {
    if (f.section != section) {
      section = f.section;
      out << section << ":\n";
    }
    out << (section.empty() ? "" : "  ") << f.key << ": " << fieldText(f) << "\n";
  }
  return out.str();
}

}  // namespace pivot::detail
