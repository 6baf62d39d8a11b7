#include <pivot/servo/view_graph.hpp>

#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/dijkstra_shortest_paths.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

namespace pivot::servo {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// Undirected graph, vertex index = view id, edge weight = cost (paper: constant cost; the session gives
// edges not verified by a homography a higher cost).
using BoostGraph = boost::adjacency_list<boost::vecS, boost::vecS, boost::undirectedS, boost::no_property,
                                         boost::property<boost::edge_weight_t, double>>;

constexpr const char* kFormat = "pivot-view-graph";
constexpr int kVersion = 1;

json isometryToJson(const Eigen::Isometry3d& T) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return rows;
}

/// A finite JSON number. @throws GraphError naming @p what.
double finiteNumber(const json& value, const std::string& what) {
  if (!value.is_number()) throw GraphError(what + " is not a number");
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw GraphError(what + " is not finite");
  return x;
}

/// An integer JSON number in [lo, hi], read without wrap-around (4294967296 is not 0).
int integerIn(const json& value, long long lo, long long hi, const std::string& what) {
  long long v = 0;
  if (value.is_number_unsigned()) {
    const auto u = value.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi)) throw GraphError(what + " = " + value.dump() + " is out of range");
    v = static_cast<long long>(u);
  } else if (value.is_number_integer()) {
    v = value.get<std::int64_t>();
  } else {
    throw GraphError(what + " is not an integer");
  }
  if (v < lo || v > hi) throw GraphError(what + " = " + value.dump() + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<int>(v);
}

const json& member(const json& object, const char* key, const std::string& what) {
  if (!object.is_object()) throw GraphError(what + " is not an object");
  const auto it = object.find(key);
  if (it == object.end()) throw GraphError(what + " has no \"" + key + "\"");
  return *it;
}

Eigen::Isometry3d isometryFromJson(const json& rows, const std::string& what) {
  if (!rows.is_array() || rows.size() != 4) throw GraphError(what + " is not a 4x4 matrix");
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r) {
    const json& row = rows[static_cast<std::size_t>(r)];
    if (!row.is_array() || row.size() != 4) throw GraphError(what + " is not a 4x4 matrix");
    for (int c = 0; c < 4; ++c) M(r, c) = finiteNumber(row[static_cast<std::size_t>(c)], what);
  }
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0 ||
      !M.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1)) || M.topRightCorner<3, 1>().norm() > 1e3) {
    throw GraphError(what + " is not a rigid transform");
  }
  Eigen::Isometry3d T;
  T.matrix() = M;
  return T;
}

std::string uniqueSuffix() {
  thread_local std::mt19937_64 rng(std::random_device{}() ^ static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count()));
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

// Creates @p path exclusively, never through a link (O_EXCL | O_NOFOLLOW: a file or symlink planted under
// that name makes this fail instead of being written through), and writes @p bytes.
void writeExclusive(const fs::path& path, const std::string& bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) throw GraphError("cannot create '" + path.string() + "': " + std::strerror(errno));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      std::error_code ec;
      fs::remove(path, ec);
      throw GraphError("cannot write '" + path.string() + "': " + why);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    std::error_code ec;
    fs::remove(path, ec);
    throw GraphError("cannot write '" + path.string() + "': " + std::strerror(errno));
  }
}

// Writes text to path through path.tmp, created exclusively (a stale temp file or a planted link is
// unlinked first — the link itself, never its target — and one planted again in between makes the
// create fail), then renamed over path (atomic on POSIX; it replaces a link, never writes through it).
void writeFileAtomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  ::unlink(tmp.c_str());
  writeExclusive(tmp, text);
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw GraphError("cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + ec.message());
  }
}

// Width and height from a PNG's IHDR, before anything is decoded.
std::optional<std::pair<std::uint32_t, std::uint32_t>> pngSize(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char h[24];
  if (!in.read(reinterpret_cast<char*>(h), sizeof h)) return std::nullopt;
  static const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (std::memcmp(h, signature, 8) != 0 || std::memcmp(h + 12, "IHDR", 4) != 0) return std::nullopt;
  auto be32 = [&](int i) { return std::uint32_t{h[i]} << 24 | std::uint32_t{h[i + 1]} << 16 | std::uint32_t{h[i + 2]} << 8 | h[i + 3]; };
  return std::make_pair(be32(16), be32(20));
}

}  // namespace

struct ViewGraph::Impl {
  std::vector<View> views;
  BoostGraph graph;
  std::vector<Edge> edges;  // insertion order, for saving and listing
};

ViewGraph::ViewGraph() : impl_(std::make_unique<Impl>()) {}
ViewGraph::~ViewGraph() = default;
ViewGraph::ViewGraph(const ViewGraph& other) : impl_(std::make_unique<Impl>(*other.impl_)) {}
ViewGraph& ViewGraph::operator=(const ViewGraph& other) {
  if (this != &other) impl_ = std::make_unique<Impl>(*other.impl_);
  return *this;
}
ViewGraph::ViewGraph(ViewGraph&&) noexcept = default;
ViewGraph& ViewGraph::operator=(ViewGraph&&) noexcept = default;

int ViewGraph::addView(View view) {
  view.id = static_cast<int>(impl_->views.size());
  impl_->views.push_back(std::move(view));
  boost::add_vertex(impl_->graph);
  return impl_->views.back().id;
}

bool ViewGraph::hasView(int id) const { return id >= 0 && id < numViews(); }

bool ViewGraph::hasEdge(int a, int b) const {
  if (!hasView(a) || !hasView(b)) return false;
  return boost::edge(static_cast<std::size_t>(a), static_cast<std::size_t>(b), impl_->graph).second;
}

bool ViewGraph::addEdge(int a, int b, int inliers, double cost) {
  if (a == b || !hasView(a) || !hasView(b) || hasEdge(a, b) || !(cost > 0.0) || !std::isfinite(cost)) return false;
  boost::add_edge(static_cast<std::size_t>(a), static_cast<std::size_t>(b), cost, impl_->graph);
  impl_->edges.push_back({std::min(a, b), std::max(a, b), inliers, cost});
  return true;
}

const View& ViewGraph::view(int id) const {
  if (!hasView(id)) throw GraphError("no view with id " + std::to_string(id));
  return impl_->views[static_cast<std::size_t>(id)];
}

bool ViewGraph::setGroundTruth(int id, const Eigen::Isometry3d& camera_world, const Eigen::Isometry3d& camera_phantom) {
  if (!hasView(id)) return false;
  View& v = impl_->views[static_cast<std::size_t>(id)];
  v.ground_truth_camera_world = camera_world;
  v.ground_truth_camera_phantom = camera_phantom;
  return true;
}

int ViewGraph::numViews() const { return static_cast<int>(impl_->views.size()); }

std::vector<Edge> ViewGraph::edges() const { return impl_->edges; }

std::vector<int> ViewGraph::shortestPath(int from, int to) const {
  if (!hasView(from) || !hasView(to)) return {};
  const auto n = boost::num_vertices(impl_->graph);
  std::vector<std::size_t> predecessor(n);
  std::vector<double> distance(n);
  boost::dijkstra_shortest_paths(
      impl_->graph, static_cast<std::size_t>(from),
      boost::predecessor_map(predecessor.data()).distance_map(distance.data()));
  std::vector<int> path;
  for (std::size_t v = static_cast<std::size_t>(to);; v = predecessor[v]) {
    path.push_back(static_cast<int>(v));
    if (v == static_cast<std::size_t>(from)) break;
    if (predecessor[v] == v) return {};  // unreachable
  }
  std::reverse(path.begin(), path.end());
  return path;
}

void ViewGraph::save(const std::string& dir_text) const {
  const fs::path dir(dir_text);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw GraphError("cannot create graph folder '" + dir.string() + "': " + ec.message());

  // 1. New images under fresh names: the old graph.json still refers only to old files.
  const std::string suffix = uniqueSuffix();
  json views = json::array();
  std::set<std::string> keep{"graph.json"};
  for (const View& v : impl_->views) {
    char name[64];
    std::snprintf(name, sizeof name, "view_%03d_%s.png", v.id, suffix.c_str());
    std::vector<unsigned char> png;
    if (v.image.empty() || !cv::imencode(".png", v.image, png)) {
      throw GraphError("cannot encode the image of view " + std::to_string(v.id));
    }
    writeExclusive(dir / name, std::string(png.begin(), png.end()));
    keep.insert(name);
    json jv;
    jv["id"] = v.id;
    jv["image"] = name;
    jv["width"] = v.image.cols;
    jv["height"] = v.image.rows;
    jv["K"] = {v.K(0, 0), v.K(0, 1), v.K(0, 2), v.K(1, 0), v.K(1, 1), v.K(1, 2), v.K(2, 0), v.K(2, 1), v.K(2, 2)};
    jv["joint_positions"] = std::vector<double>(v.joint_positions.data(), v.joint_positions.data() + v.joint_positions.size());
    jv["capture_time_s"] = v.capture_time_s;
    if (v.breathing_phase_rad) jv["breathing_phase_rad"] = *v.breathing_phase_rad;
    if (v.ground_truth_camera_world) jv["ground_truth_camera_world"] = isometryToJson(*v.ground_truth_camera_world);
    if (v.ground_truth_camera_phantom) jv["ground_truth_camera_phantom"] = isometryToJson(*v.ground_truth_camera_phantom);
    views.push_back(jv);
  }
  json edges = json::array();
  for (const Edge& e : impl_->edges) edges.push_back({{"a", e.a}, {"b", e.b}, {"inliers", e.inliers}, {"cost", e.cost}});
  const json doc = {{"format", kFormat}, {"version", kVersion}, {"views", views}, {"edges", edges}};

  // 2. The commit point: graph.json replaced atomically.
  writeFileAtomically(dir / "graph.json", doc.dump(1));

  // 3. Only now remove images no longer referenced.
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && name.rfind("view_", 0) == 0 && entry.path().extension() == ".png" && !keep.count(name)) {
      fs::remove(entry.path(), ec);
    }
  }
}

ViewGraph ViewGraph::load(const std::string& dir_text, const vision::HomographyEstimator& estimator, const GraphLimits& limits) {
  const fs::path dir(dir_text);
  const fs::path index = dir / "graph.json";
  std::error_code ec;
  if (fs::is_symlink(index, ec)) throw GraphError("'" + index.string() + "' is a symbolic link (refused)");
  std::ifstream in(index);
  if (!in) throw GraphError("'" + dir.string() + "' is not a view graph folder (no readable graph.json)");
  if (fs::file_size(index, ec) > 64u * 1024 * 1024) throw GraphError("'" + index.string() + "' is over 64 MiB");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw GraphError("'" + index.string() + "' is not valid JSON: " + e.what());
  }
  if (limits.dof != -1 && (limits.dof < 1 || limits.dof > 64)) throw GraphError("GraphLimits: dof must be -1 or 1…64");
  const bool joint_limits = limits.q_min.size() > 0 || limits.q_max.size() > 0;
  if (joint_limits && (limits.dof < 1 || limits.q_min.size() != limits.dof || limits.q_max.size() != limits.dof)) {
    throw GraphError("GraphLimits: q_min and q_max need dof entries");
  }
  ViewGraph graph;
  try {
    if (!doc.is_object()) throw GraphError("'" + index.string() + "' is not a JSON object");
    if (doc.value("format", json()) != kFormat) throw GraphError("'" + index.string() + "' is not a pivot view graph");
    if (doc.value("version", json()) != kVersion) {
      throw GraphError("'" + index.string() + "' has unsupported version " + doc.value("version", json()).dump());
    }
    const json& views = member(doc, "views", "graph.json");
    if (!views.is_array()) throw GraphError("views is not an array");
    if (views.size() > static_cast<std::size_t>(limits.max_views)) throw GraphError("more than " + std::to_string(limits.max_views) + " views");
    int dof = limits.dof;
    for (std::size_t k = 0; k < views.size(); ++k) {
      const std::string what = "view " + std::to_string(k);
      const json& jv = views[k];
      if (integerIn(member(jv, "id", what), 0, INT_MAX, what + " id") != static_cast<int>(k)) {
        throw GraphError("view ids are not 0, 1, 2, … in order");
      }
      const json& jname = member(jv, "image", what);
      if (!jname.is_string()) throw GraphError(what + " image is not a file name");
      const std::string name = jname.get<std::string>();
      if (name.empty() || name.size() > 255 || name.front() == '.' || name.find('/') != std::string::npos ||
          name.find('\\') != std::string::npos || name.find("..") != std::string::npos || name.find('\0') != std::string::npos) {
        throw GraphError(what + " names an image outside the folder");
      }
      const int width = integerIn(member(jv, "width", what), 1, limits.max_image_side_px, what + " width");
      const int height = integerIn(member(jv, "height", what), 1, limits.max_image_side_px, what + " height");
      const fs::path image_path = dir / name;
      if (fs::is_symlink(image_path, ec) || !fs::is_regular_file(image_path, ec)) {
        throw GraphError("image '" + name + "' of " + what + " is missing or not a regular file");
      }
      const auto header = pngSize(image_path);
      if (!header) throw GraphError("image '" + name + "' of " + what + " is missing or corrupt (not a PNG)");
      if (header->first != static_cast<std::uint32_t>(width) || header->second != static_cast<std::uint32_t>(height)) {
        throw GraphError("image '" + name + "' does not have the size recorded in graph.json");
      }
      View v;
      v.image = cv::imread(image_path.string(), cv::IMREAD_COLOR);
      if (v.image.empty()) throw GraphError("image '" + name + "' of " + what + " is missing or corrupt");
      if (v.image.cols != width || v.image.rows != height) throw GraphError("image '" + name + "' does not have the size recorded in graph.json");

      const json& jK = member(jv, "K", what);
      if (!jK.is_array() || jK.size() != 9) throw GraphError("K of " + what + " does not have 9 entries");
      for (int i = 0; i < 9; ++i) v.K(i / 3, i % 3) = finiteNumber(jK[static_cast<std::size_t>(i)], "K of " + what);
      const double fx = v.K(0, 0), fy = v.K(1, 1), cx = v.K(0, 2), cy = v.K(1, 2);
      if (!(fx > 0 && fx <= limits.max_focal_px && fy > 0 && fy <= limits.max_focal_px)) {
        throw GraphError("K of " + what + ": focal lengths must lie in (0, " + std::to_string(limits.max_focal_px) + "] px");
      }
      if (std::abs(cx) > 4.0 * width || std::abs(cy) > 4.0 * height || std::abs(v.K(0, 1)) > limits.max_focal_px ||
          v.K(1, 0) != 0 || v.K(2, 0) != 0 || v.K(2, 1) != 0 || v.K(2, 2) != 1) {
        throw GraphError("K of " + what + " is not a camera matrix of a " + std::to_string(width) + "x" + std::to_string(height) + " image");
      }

      const json& jq = member(jv, "joint_positions", what);
      if (!jq.is_array() || jq.empty() || jq.size() > 64) throw GraphError("joint_positions of " + what + " is not a joint vector");
      if (dof == -1) dof = static_cast<int>(jq.size());  // without limits: at least the same length in every view
      if (static_cast<int>(jq.size()) != dof) {
        throw GraphError("joint_positions of " + what + " has " + std::to_string(jq.size()) + " entries, expected " + std::to_string(dof));
      }
      v.joint_positions.resize(dof);
      for (int i = 0; i < dof; ++i) {
        const double q = finiteNumber(jq[static_cast<std::size_t>(i)], "joint " + std::to_string(i + 1) + " of " + what);
        if (joint_limits && (q < limits.q_min[i] || q > limits.q_max[i])) {
          throw GraphError("joint " + std::to_string(i + 1) + " of " + what + " = " + std::to_string(q) + " is outside its limits [" +
                           std::to_string(limits.q_min[i]) + ", " + std::to_string(limits.q_max[i]) + "]");
        }
        v.joint_positions[i] = q;
      }
      v.capture_time_s = jv.contains("capture_time_s") ? finiteNumber(jv["capture_time_s"], "capture_time_s of " + what) : 0.0;
      if (v.capture_time_s < 0) throw GraphError("capture_time_s of " + what + " is negative");
      if (jv.contains("breathing_phase_rad")) {
        const double phase = finiteNumber(jv["breathing_phase_rad"], "breathing_phase_rad of " + what);
        if (phase < 0 || phase >= 2.0 * std::numbers::pi) {
          throw GraphError("breathing_phase_rad of " + what + " must lie in [0, 2π)");
        }
        v.breathing_phase_rad = phase;
      }
      if (jv.contains("ground_truth_camera_world")) v.ground_truth_camera_world = isometryFromJson(jv["ground_truth_camera_world"], "ground truth of " + what);
      if (jv.contains("ground_truth_camera_phantom")) v.ground_truth_camera_phantom = isometryFromJson(jv["ground_truth_camera_phantom"], "ground truth of " + what);
      v.features = estimator.describe(v.image);
      graph.addView(std::move(v));
    }
    const json& edges = member(doc, "edges", "graph.json");
    if (!edges.is_array()) throw GraphError("edges is not an array");
    const long long last = static_cast<long long>(views.size()) - 1;
    for (std::size_t k = 0; k < edges.size(); ++k) {
      const std::string what = "edge " + std::to_string(k);
      const json& je = edges[k];
      if (last < 0) throw GraphError(what + " in a graph without views");
      const int a = integerIn(member(je, "a", what), 0, last, what + " a");
      const int b = integerIn(member(je, "b", what), 0, last, what + " b");
      const int inliers = je.contains("inliers") ? integerIn(je["inliers"], 0, 10'000'000, what + " inliers") : 0;
      const double cost = je.contains("cost") ? finiteNumber(je["cost"], what + " cost") : 1.0;
      if (!(cost > 0.0) || cost > 1e6) throw GraphError(what + " cost must lie in (0, 1e6]");
      if (!graph.addEdge(a, b, inliers, cost)) {
        throw GraphError("edge " + std::to_string(a) + "–" + std::to_string(b) + " is invalid or repeated");
      }
    }
  } catch (const json::exception& e) {
    throw GraphError("'" + index.string() + "' is incomplete or has wrong types: " + e.what());
  } catch (const cv::Exception& e) {
    throw GraphError("'" + index.string() + "': an image could not be read: " + e.what());
  }
  return graph;
}

}  // namespace pivot::servo
