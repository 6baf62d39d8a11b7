#include <pivot/servo/view_graph.hpp>

#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/dijkstra_shortest_paths.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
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

Eigen::Isometry3d isometryFromJson(const json& rows, const std::string& what) {
  if (!rows.is_array() || rows.size() != 4) throw GraphError(what + " is not a 4x4 matrix");
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r) {
    const json& row = rows[static_cast<std::size_t>(r)];
    if (!row.is_array() || row.size() != 4) throw GraphError(what + " is not a 4x4 matrix");
    for (int c = 0; c < 4; ++c) M(r, c) = row[static_cast<std::size_t>(c)].get<double>();
  }
  if (!M.allFinite()) throw GraphError(what + " is not finite");
  Eigen::Isometry3d T;
  T.matrix() = M;
  return T;
}

std::string uniqueSuffix() {
  static std::mt19937_64 rng(static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count()));
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

// Writes text to path through path.tmp + fsync-free rename (rename is atomic on POSIX).
void writeFileAtomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw GraphError("cannot write '" + tmp.string() + "'");
    out << text;
    out.flush();
    if (!out) throw GraphError("cannot write '" + tmp.string() + "'");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw GraphError("cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + ec.message());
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
    if (v.image.empty() || !cv::imwrite((dir / name).string(), v.image)) {
      throw GraphError("cannot write image of view " + std::to_string(v.id) + " to '" + (dir / name).string() + "'");
    }
    keep.insert(name);
    json jv;
    jv["id"] = v.id;
    jv["image"] = name;
    jv["width"] = v.image.cols;
    jv["height"] = v.image.rows;
    jv["K"] = {v.K(0, 0), v.K(0, 1), v.K(0, 2), v.K(1, 0), v.K(1, 1), v.K(1, 2), v.K(2, 0), v.K(2, 1), v.K(2, 2)};
    jv["joint_positions"] = std::vector<double>(v.joint_positions.data(), v.joint_positions.data() + v.joint_positions.size());
    jv["capture_time_s"] = v.capture_time_s;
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

ViewGraph ViewGraph::load(const std::string& dir_text, const vision::HomographyEstimator& estimator) {
  const fs::path dir(dir_text);
  const fs::path index = dir / "graph.json";
  std::ifstream in(index);
  if (!in) throw GraphError("'" + dir.string() + "' is not a view graph folder (no readable graph.json)");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw GraphError("'" + index.string() + "' is not valid JSON: " + e.what());
  }
  ViewGraph graph;
  try {
    if (doc.value("format", "") != kFormat) throw GraphError("'" + index.string() + "' is not a pivot view graph");
    if (doc.value("version", 0) != kVersion) {
      throw GraphError("'" + index.string() + "' has unsupported version " + doc.value("version", json()).dump());
    }
    const json& views = doc.at("views");
    for (std::size_t k = 0; k < views.size(); ++k) {
      const json& jv = views[k];
      if (jv.at("id").get<int>() != static_cast<int>(k)) throw GraphError("view ids are not 0, 1, 2, … in order");
      const std::string name = jv.at("image").get<std::string>();
      if (name.find('/') != std::string::npos || name.find("..") != std::string::npos) {
        throw GraphError("view " + std::to_string(k) + " names an image outside the folder");
      }
      View v;
      v.image = cv::imread((dir / name).string(), cv::IMREAD_COLOR);
      if (v.image.empty()) throw GraphError("image '" + name + "' of view " + std::to_string(k) + " is missing or corrupt");
      if (v.image.cols != jv.at("width").get<int>() || v.image.rows != jv.at("height").get<int>()) {
        throw GraphError("image '" + name + "' does not have the size recorded in graph.json");
      }
      const auto K = jv.at("K").get<std::vector<double>>();
      if (K.size() != 9) throw GraphError("K of view " + std::to_string(k) + " does not have 9 entries");
      for (int i = 0; i < 9; ++i) v.K(i / 3, i % 3) = K[static_cast<std::size_t>(i)];
      if (!v.K.allFinite() || std::abs(v.K.determinant()) < 1e-12) throw GraphError("K of view " + std::to_string(k) + " is invalid");
      const auto q = jv.at("joint_positions").get<std::vector<double>>();
      v.joint_positions = Eigen::Map<const Eigen::VectorXd>(q.data(), static_cast<Eigen::Index>(q.size()));
      v.capture_time_s = jv.value("capture_time_s", 0.0);
      if (jv.contains("ground_truth_camera_world")) v.ground_truth_camera_world = isometryFromJson(jv["ground_truth_camera_world"], "ground truth of view " + std::to_string(k));
      if (jv.contains("ground_truth_camera_phantom")) v.ground_truth_camera_phantom = isometryFromJson(jv["ground_truth_camera_phantom"], "ground truth of view " + std::to_string(k));
      v.features = estimator.describe(v.image);
      graph.addView(std::move(v));
    }
    for (const json& je : doc.at("edges")) {
      const int a = je.at("a").get<int>(), b = je.at("b").get<int>();
      if (!graph.addEdge(a, b, je.value("inliers", 0), je.value("cost", 1.0))) {
        throw GraphError("edge " + std::to_string(a) + "–" + std::to_string(b) + " is invalid or repeated");
      }
    }
  } catch (const json::exception& e) {
    throw GraphError("'" + index.string() + "' is incomplete or has wrong types: " + e.what());
  }
  return graph;
}

}  // namespace pivot::servo
