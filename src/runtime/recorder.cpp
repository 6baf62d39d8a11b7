#include <pivot/runtime/recorder.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace pivot::runtime {

Recorder::Recorder(std::size_t sample_capacity, std::size_t event_capacity)
    : samples_(std::max<std::size_t>(1, sample_capacity)), events_(std::max<std::size_t>(1, event_capacity)) {}

void Recorder::record(const RecordSample& sample) {
  std::lock_guard lock(mutex_);
  samples_[next_sample_] = sample;  // inline joint vectors: a copy, no allocation
  next_sample_ = (next_sample_ + 1) % samples_.size();
  if (sample_count_ < samples_.size()) {
    ++sample_count_;
  } else {
    ++overwritten_;
  }
}

void Recorder::event(double time_s, const char* text) {
  std::lock_guard lock(mutex_);
  RecordEvent& e = events_[next_event_];
  e.time_s = time_s;
  std::snprintf(e.text.data(), e.text.size(), "%s", text);
  next_event_ = (next_event_ + 1) % events_.size();
  event_count_ = std::min(event_count_ + 1, events_.size());
}

void Recorder::clear() {
  std::lock_guard lock(mutex_);
  next_sample_ = sample_count_ = next_event_ = event_count_ = 0;
  overwritten_ = 0;
}

std::vector<RecordSample> Recorder::samples() const {
  std::lock_guard lock(mutex_);
  std::vector<RecordSample> out;
  out.reserve(sample_count_);
  const std::size_t first = (next_sample_ + samples_.size() - sample_count_) % samples_.size();
  for (std::size_t k = 0; k < sample_count_; ++k) out.push_back(samples_[(first + k) % samples_.size()]);
  return out;
}

std::vector<RecordEvent> Recorder::events() const {
  std::lock_guard lock(mutex_);
  std::vector<RecordEvent> out;
  const std::size_t first = (next_event_ + events_.size() - event_count_) % events_.size();
  for (std::size_t k = 0; k < event_count_; ++k) out.push_back(events_[(first + k) % events_.size()]);
  return out;
}

std::size_t Recorder::sampleCount() const {
  std::lock_guard lock(mutex_);
  return sample_count_;
}

std::uint64_t Recorder::overwritten() const {
  std::lock_guard lock(mutex_);
  return overwritten_;
}

std::string Recorder::csv(const std::vector<std::string>& joint_names) const {
  const std::vector<RecordSample> rows = samples();
  std::ostringstream s;
  s << "time_s,state,robot_link,mpd_px,rcm_deviation_mm,lambda,current_vertex,target_vertex,next_vertex,moving,"
       "e_vx,e_vy,e_vz,e_wx,e_wy,e_wz";
  for (const auto& n : joint_names) s << ",q_" << n;
  for (const auto& n : joint_names) s << ",q_command_" << n;
  s << '\n';
  s.precision(9);
  for (const RecordSample& r : rows) {
    s << r.time_s << ',' << r.state << ',' << r.robot_link << ',' << r.mpd_px << ',' << 1e3 * r.rcm_deviation_m << ','
      << r.lambda << ',' << r.current_vertex << ',' << r.target_vertex << ',' << r.next_vertex << ',' << (r.moving ? 1 : 0);
    for (int k = 0; k < 6; ++k) s << ',' << r.task_error[k];
    for (std::size_t j = 0; j < joint_names.size(); ++j) s << ',' << (static_cast<Eigen::Index>(j) < r.q.size() ? r.q[static_cast<Eigen::Index>(j)] : 0.0);
    for (std::size_t j = 0; j < joint_names.size(); ++j) {
      s << ',' << (static_cast<Eigen::Index>(j) < r.q_command.size() ? r.q_command[static_cast<Eigen::Index>(j)] : 0.0);
    }
    s << '\n';
  }
  return s.str();
}

namespace {
void writeAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << text;
    if (!out) throw std::runtime_error("cannot write '" + tmp + "'");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error("cannot write '" + path + "'");
  }
}
}  // namespace

void Recorder::writeCsv(const std::string& path, const std::vector<std::string>& joint_names) const {
  writeAtomically(path, csv(joint_names));
}

void Recorder::writeEvents(const std::string& path) const {
  std::ostringstream s;
  s.precision(6);
  s.setf(std::ios::fixed);
  for (const RecordEvent& e : events()) s << e.time_s << '\t' << e.text.data() << '\n';
  writeAtomically(path, s.str());
}

}  // namespace pivot::runtime
