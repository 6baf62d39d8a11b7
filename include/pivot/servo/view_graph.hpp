#pragma once
/// @file
/// The graph of stored views (paper Fig. pipe): a vertex per captured view, edges between views that can
/// be related by one homography, Dijkstra at constant edge cost (Boost.Graph). Saved as a folder of PNGs
/// plus graph.json, written atomically: every file is created exclusively without following links
/// (O_EXCL | O_NOFOLLOW) in the graph folder, and graph.json is renamed into place last.

#include <pivot/robot/robot_model.hpp>
#include <pivot/vision/homography.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::servo {

/// Thrown by load/save with a message saying what is wrong (the graph on disk is never half-written).
class GraphError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One stored view.
struct View {
  int id = -1;
  cv::Mat image;                  ///< processed BGR image (working size, e.g. 320×240)
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  ///< K′ of the processed image
  vision::ViewFeatures features;  ///< cached for homography estimation (recomputed on load)
  Eigen::VectorXd joint_positions;  ///< q at capture (rad)
  double capture_time_s = 0.0;
  /// The ventilator's phase at capture (rad, [0, 2π)), when a ventilator signal was connected
  /// (docs/method.md §respiratory-compensation).
  std::optional<double> breathing_phase_rad;
  /// Evaluation only (simulator ground truth): camera pose in the world and relative to the phantom's
  /// tissue (runtime::WorldTruth::T_world_tissue: the organs the view shows, which breathe with the patient).
  std::optional<Eigen::Isometry3d> ground_truth_camera_world;
  std::optional<Eigen::Isometry3d> ground_truth_camera_phantom;
};

struct Edge {
  int a = -1, b = -1;
  int inliers = 0;    ///< of the homography that verified the edge; 0 for an edge added by capture order only
  double cost = 1.0;  ///< Dijkstra edge cost (constant 1 for verified edges)
};

/// What load() accepts beyond the file's own consistency: the robot's joints and the camera's range.
/// Every value of graph.json is checked; a graph that breaks any of these is refused whole.
struct GraphLimits {
  /// Joint vectors must have this many entries (-1: any length, 1…64).
  int dof = -1;
  /// When not empty (size dof): each joint position must lie in [q_min_i, q_max_i] (rad or m).
  Eigen::VectorXd q_min, q_max;
  double max_focal_px = 1e5;  ///< fx, fy in (0, max_focal_px]
  int max_image_side_px = 8192;
  int max_views = 10000;

  /// The DOF and position limits of @p model (what a program that drives that robot passes to load()).
  static GraphLimits forRobot(const robot::RobotModel& model) {
    GraphLimits limits;
    limits.dof = model.nq();
    limits.q_min = model.positionLower();
    limits.q_max = model.positionUpper();
    return limits;
  }
};

class ViewGraph {
 public:
  ViewGraph();
  ~ViewGraph();
  ViewGraph(const ViewGraph&);
  ViewGraph& operator=(const ViewGraph&);
  ViewGraph(ViewGraph&&) noexcept;
  ViewGraph& operator=(ViewGraph&&) noexcept;

  /// Adds a view; its id is assigned (0, 1, 2, …) and returned.
  int addView(View view);
  /// Adds an undirected edge of Dijkstra cost @p cost (> 0); false if a vertex does not exist, a == b,
  /// the edge exists or the cost is not positive.
  bool addEdge(int a, int b, int inliers = 0, double cost = 1.0);
  bool hasView(int id) const;
  bool hasEdge(int a, int b) const;
  const View& view(int id) const;   ///< @throws GraphError for an unknown id
  /// Evaluation only: sets the ground-truth camera poses of a view; false for an unknown id.
  bool setGroundTruth(int id, const Eigen::Isometry3d& camera_world, const Eigen::Isometry3d& camera_phantom);
  int numViews() const;
  std::vector<Edge> edges() const;
  /// Dijkstra over the edge costs: the vertices from @p from to @p to inclusive; empty if no path.
  std::vector<int> shortestPath(int from, int to) const;

  /// Writes DIR/view_NNN.png + DIR/graph.json into a temporary folder, then renames it over @p dir.
  void save(const std::string& dir) const;
  /// Loads a graph saved by save(); refuses (GraphError, saying which value) a corrupt, incomplete or
  /// out-of-range folder: finite K with positive focal lengths in range, joint vectors of @p limits' DOF
  /// inside its limits, integers in range (no wrap-around), edges between existing vertices, images of
  /// the recorded size (checked in the PNG header before decoding). Features are recomputed with
  /// @p estimator. Nothing is changed on failure: the caller keeps the graph it has.
  static ViewGraph load(const std::string& dir, const vision::HomographyEstimator& estimator, const GraphLimits& limits = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::servo
