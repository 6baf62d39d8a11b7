#pragma once
/// @file
/// Checks every `pivot` subcommand shares (issue 14): numeric options that must be finite and in range
/// (an error naming the option), output paths whose folder must exist, outputs written to a temp file in
/// the same folder and renamed only when every output of the command succeeded, and image dimensions
/// read from the file's header before anything is decoded.

#include <CLI/CLI.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace pivot::apps {

/// The default image size limit of every command that reads images (--max-pixels raises it).
inline constexpr double kDefaultMaxPixels = 50e6;

/// The help of the servo's options beyond the paper, shared by `pivot scenario` and `pivot gui`.
inline constexpr const char* kTrocarFollowingHelp =
    "the RCM target follows the patient's port from the measured external torques (beyond the paper; default off: "
    "the paper's fixed RCM)";
inline constexpr const char* kBreathingCompensationHelp =
    "remove the breathing's periodic part from the task error using the ventilator's sync signal (beyond the paper, "
    "docs/method.md §respiratory-compensation; default off)";

/// `--servo FILE` and `--servo-set KEY=VALUE` (repeatable): the servo's parameters (servo/session_config.hpp),
/// applied in that order after the command's own servo options, so they win over them.
inline void addServoParamOptions(CLI::App& app, std::string& file, std::vector<std::string>& overrides) {
  app.add_option("--servo", file,
                 "servo parameters YAML: top-level keys and the sections controller, trocar_follower, breathing_compensation "
                 "(README §Servo parameters; `pivot scenario --print-servo-params` lists them all); applied over the flags")
      ->check(CLI::ExistingFile);
  app.add_option("--servo-set", overrides,
                 "override one servo parameter after --servo, e.g. --servo-set trocar_follower.dead_band_n=0.1 (repeatable)");
}

/// A CLI11 check: a finite number in [lo, hi]. CLI::Range lets NaN through (every comparison with NaN is
/// false); this does not. CLI11 prefixes the message with the option's name.
inline CLI::Validator finiteIn(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        std::size_t used = 0;
        double value = 0.0;
        try {
          value = std::stod(text, &used);
        } catch (const std::exception&) {
          return "'" + text + "' is not a number";
        }
        if (used != text.size()) return "'" + text + "' is not a number";
        if (!std::isfinite(value)) return "'" + text + "' is not a finite number";
        if (value < lo || value > hi) {
          std::ostringstream out;
          out << "'" << text << "' is outside [" << lo << ", " << hi << "]";
          return out.str();
        }
        return {};
      },
      "FINITE in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

/// @throws CLI::ValidationError naming @p option when @p path's folder does not exist (or is not a folder).
inline void requireOutputFolder(const std::string& path, const std::string& option) {
  if (path.empty()) return;
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty() && !std::filesystem::is_directory(parent, ec)) {
    throw CLI::ValidationError(option, "the folder '" + parent.string() + "' does not exist");
  }
}

/// A command's outputs, each written to an exclusive temp file beside its target (O_EXCL | O_NOFOLLOW:
/// a planted file or link is never written through) and renamed into place only by commit(). Whatever
/// was not committed is removed when the object goes, so a failing command leaves none of its outputs.
class AtomicOutputs {
 public:
  AtomicOutputs() = default;
  AtomicOutputs(const AtomicOutputs&) = delete;
  AtomicOutputs& operator=(const AtomicOutputs&) = delete;
  ~AtomicOutputs() {
    for (const auto& [temp, target] : staged_) {
      std::error_code ec;
      std::filesystem::remove(temp, ec);
    }
  }
  /// A fresh temp path beside @p target with the same extension (so writers that choose the format by
  /// extension still do), created empty and exclusively. @throws std::runtime_error naming @p target.
  std::string stage(const std::string& target) {
    namespace fs = std::filesystem;
    const fs::path t(target);
    std::error_code exists_ec;
    if (fs::is_directory(t, exists_ec)) throw std::runtime_error("cannot write '" + target + "': it is a folder");
    const fs::path folder = t.parent_path().empty() ? fs::path(".") : t.parent_path();
    std::random_device device;
    for (int attempt = 0; attempt < 16; ++attempt) {
      const fs::path temp = folder / ("." + t.stem().string() + ".tmp-" + std::to_string(device()) + t.extension().string());
      const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
      if (fd >= 0) {
        ::close(fd);
        staged_.emplace_back(temp.string(), target);
        return temp.string();
      }
      if (errno != EEXIST) break;
    }
    throw std::runtime_error("cannot create a temporary file beside '" + target + "': " + std::strerror(errno));
  }
  /// Stages @p target and writes @p content to it.
  void writeText(const std::string& target, const std::string& content) {
    const std::string temp = stage(target);
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    out << content;
    out.close();
    if (!out) throw std::runtime_error("cannot write '" + target + "'");
  }
  /// Renames every staged file onto its target.
  void commit() {
    for (const auto& [temp, target] : staged_) {
      std::error_code ec;
      std::filesystem::rename(temp, target, ec);
      if (ec) throw std::runtime_error("cannot move the output into place at '" + target + "': " + ec.message());
    }
    staged_.clear();
  }

 private:
  std::vector<std::pair<std::string, std::string>> staged_;
};

struct ImageSize {
  std::uint64_t width = 0, height = 0;
};

/// Width and height from the header of a PNG, JPEG, BMP or PNM file, without decoding it.
/// @throws std::runtime_error for an unreadable file, another format or a malformed header.
inline ImageSize imageHeaderSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read image '" + path + "'");
  std::vector<unsigned char> head(64 * 1024);
  in.read(reinterpret_cast<char*>(head.data()), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  auto be16 = [&](std::size_t i) { return static_cast<std::uint32_t>(head[i] << 8 | head[i + 1]); };
  auto be32 = [&](std::size_t i) { return be16(i) << 16 | be16(i + 2); };
  auto le32 = [&](std::size_t i) {
    return static_cast<std::uint32_t>(head[i] | head[i + 1] << 8 | head[i + 2] << 16 | static_cast<std::uint32_t>(head[i + 3]) << 24);
  };
  const auto bad = [&](const char* what) { return std::runtime_error("image '" + path + "': " + what); };
  if (head.size() >= 24 && head[0] == 0x89 && head[1] == 'P' && head[2] == 'N' && head[3] == 'G') {
    return {be32(16), be32(20)};
  }
  if (head.size() >= 4 && head[0] == 0xFF && head[1] == 0xD8) {
    // Walk the markers to the first start-of-frame (SOF0…SOF15 but DHT C4, JPG C8, DAC CC).
    std::size_t i = 2;
    while (i + 9 < head.size()) {
      if (head[i] != 0xFF) throw bad("malformed JPEG header");
      const unsigned marker = head[i + 1];
      if (marker == 0xFF) {
        ++i;
        continue;
      }
      const std::uint32_t length = be16(i + 2);
      if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
        return {be16(i + 7), be16(i + 5)};
      }
      if (length < 2) throw bad("malformed JPEG header");
      i += 2 + length;
    }
    throw bad("no JPEG frame header in the first 64 KiB");
  }
  if (head.size() >= 26 && head[0] == 'B' && head[1] == 'M') {
    const auto h = static_cast<std::int32_t>(le32(22));
    return {le32(18), static_cast<std::uint64_t>(h < 0 ? -static_cast<std::int64_t>(h) : h)};
  }
  if (head.size() >= 3 && head[0] == 'P' && head[1] >= '1' && head[1] <= '6') {
    std::string text(head.begin() + 2, head.end());
    std::istringstream stream;
    std::string cleaned;
    for (std::istringstream lines(text); std::getline(lines, text);) {
      cleaned += text.substr(0, text.find('#')) + "\n";
      if (cleaned.size() > 256) break;
    }
    stream.str(cleaned);
    std::uint64_t w = 0, h = 0;
    if (!(stream >> w >> h)) throw bad("malformed PNM header");
    return {w, h};
  }
  throw bad("unsupported format (pivot reads PNG, JPEG, BMP and PNM images)");
}

/// @throws std::runtime_error when the header says the image has more than @p max_pixels pixels.
inline ImageSize checkImageSize(const std::string& path, double max_pixels) {
  const ImageSize size = imageHeaderSize(path);
  const double pixels = static_cast<double>(size.width) * static_cast<double>(size.height);
  if (size.width == 0 || size.height == 0) throw std::runtime_error("image '" + path + "' has no pixels (header says " +
                                                                    std::to_string(size.width) + "x" + std::to_string(size.height) + ")");
  if (pixels > max_pixels) {
    std::ostringstream out;
    out << "image '" << path << "' is " << size.width << "x" << size.height << " (" << pixels / 1e6
        << " MP), over the limit of " << max_pixels / 1e6 << " MP (raise it with --max-pixels)";
    throw std::runtime_error(out.str());
  }
  return size;
}

/// Adds --max-pixels to @p app.
inline CLI::Option* addMaxPixelsOption(CLI::App& app, double& max_pixels) {
  return app.add_option("--max-pixels", max_pixels, "refuse images with more pixels than this (read from the header before decoding)")
      ->check(finiteIn(1.0, 1e10))
      ->capture_default_str();
}

}  // namespace pivot::apps
