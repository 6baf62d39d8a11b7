#pragma once
/// @file
/// The runtime's recorder: one sample per control tick (time series, CSV) and an event log (state
/// changes, watchdogs, requests). Fixed capacity, preallocated: recording on the control thread never
/// allocates; the oldest entries are overwritten when full. Thread-safe.

#include <pivot/robot/joint_vector.hpp>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

namespace pivot::runtime {

struct RecordSample {
  double time_s = 0.0;
  int state = 0;                    ///< servo::SessionState as int
  int robot_link = 0;               ///< RobotLink as int
  robot::JointVector q;             ///< measured
  robot::JointVector q_command;
  Eigen::Matrix<double, 6, 1> task_error = Eigen::Matrix<double, 6, 1>::Zero();
  double mpd_px = -1.0;
  double rcm_deviation_m = 0.0;     ///< as the controller computes it (model)
  double lambda = 1.0;
  int current_vertex = -1, target_vertex = -1, next_vertex = -1;
  bool moving = false;
};

struct RecordEvent {
  double time_s = 0.0;
  std::array<char, 120> text{};     ///< NUL-terminated, truncated
};

class Recorder {
 public:
  Recorder(std::size_t sample_capacity, std::size_t event_capacity);

  void record(const RecordSample& sample);   ///< no allocation
  void event(double time_s, const char* text);  ///< no allocation (text truncated to 119 chars)
  void clear();

  std::vector<RecordSample> samples() const;  ///< oldest first
  std::vector<RecordEvent> events() const;
  std::size_t sampleCount() const;
  std::uint64_t overwritten() const;          ///< samples lost to the capacity

  /// time series as CSV (header + one row per sample); q columns named after @p joint_names.
  std::string csv(const std::vector<std::string>& joint_names) const;
  /// Writes csv() to @p path (temporary file, then renamed). @throws std::runtime_error.
  void writeCsv(const std::string& path, const std::vector<std::string>& joint_names) const;
  /// "time_s<TAB>text" lines.
  void writeEvents(const std::string& path) const;

 private:
  mutable std::mutex mutex_;
  std::vector<RecordSample> samples_;
  std::size_t next_sample_ = 0, sample_count_ = 0;
  std::uint64_t overwritten_ = 0;
  std::vector<RecordEvent> events_;
  std::size_t next_event_ = 0, event_count_ = 0;
};

}  // namespace pivot::runtime
