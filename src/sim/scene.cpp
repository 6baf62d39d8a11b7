#include "scene.hpp"

#include <pivot/sim/simulation.hpp>

#include <urdf_parser/urdf_parser.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>
#include <set>
#include <sstream>

namespace pivot::sim::detail {
namespace {

constexpr double kPi = std::numbers::pi;

std::string num(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.9g", std::abs(v) < 1e-12 ? 0.0 : v);
  return buffer;
}
std::string vec(const Eigen::Vector3d& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }
std::string quat(const Eigen::Quaterniond& q) {
  return num(q.w()) + " " + num(q.x()) + " " + num(q.y()) + " " + num(q.z());
}
Eigen::Quaterniond toEigen(const urdf::Rotation& r) { return Eigen::Quaterniond(r.w, r.x, r.y, r.z).normalized(); }
Eigen::Vector3d toEigen(const urdf::Vector3& v) { return {v.x, v.y, v.z}; }

// ---------------------------------------------------------------- robot from the URDF

bool subtreeContains(const urdf::Link& link, const std::string& name) {
  if (link.name == name) return true;
  for (const auto& child : link.child_links)
    if (child && subtreeContains(*child, name)) return true;
  return false;
}

/// A subtree is left out when it holds another scope's optical frame and not the selected one.
bool excluded(const urdf::Link& link, const SceneSpec& spec, const std::vector<std::string>& excluded_tips) {
  if (subtreeContains(link, spec.scope.link_optical)) return false;
  for (const auto& tip : excluded_tips)
    if (subtreeContains(link, tip)) return true;
  return false;
}

bool subtreeHasActuatedJoint(const urdf::Link& link) {  // NOLINT(misc-no-recursion)
  for (const auto& child : link.child_links) {
    if (!child) continue;
    const auto& j = child->parent_joint;
    if (j && (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS)) return true;
    if (subtreeHasActuatedJoint(*child)) return true;
  }
  return false;
}

/// Links carrying an endoscope optical frame other than the selected one are left out, with their
/// whole subtree: the world holds only the scope on the flange.
/// The scope's mount (hand-eye) is the highest fixed joint below which there is neither an actuated joint
/// nor another scope; the joints above it are the arm's (link-length errors), those below the scope's own
/// rigid geometry (no error of their own).
void emitLink(std::ostringstream& out, const urdf::Link& link, const SceneSpec& spec,
              const std::vector<std::string>& excluded_tips, int indent,
              bool& below_mount) {  // NOLINT(misc-no-recursion)
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  const urdf::Joint* joint = link.parent_joint.get();
  Eigen::Vector3d pos = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rot = Eigen::Quaterniond::Identity();
  bool is_mount = false;
  if (joint) {
    pos = toEigen(joint->parent_to_joint_origin_transform.position);
    rot = toEigen(joint->parent_to_joint_origin_transform.rotation);
    bool other_scope = false;
    for (const auto& tip : excluded_tips) other_scope = other_scope || subtreeContains(link, tip);
    is_mount = !below_mount && joint->type == urdf::Joint::FIXED && !subtreeHasActuatedJoint(link) && !other_scope;
    if (spec.origin_error && (!below_mount || is_mount)) {
      const Eigen::Isometry3d error = spec.origin_error(joint->name, pos, is_mount);
      const Eigen::Isometry3d origin = error * (Eigen::Translation3d(pos) * rot);
      pos = origin.translation();
      rot = Eigen::Quaterniond(origin.linear()).normalized();
    }
  }
  const bool restore_mount = below_mount;
  if (is_mount) below_mount = true;
  out << pad << "<body name=\"" << link.name << "\" pos=\"" << vec(pos) << "\" quat=\"" << quat(rot) << "\">\n";
  if (joint) {
    switch (joint->type) {
      case urdf::Joint::FIXED:
        break;
      case urdf::Joint::REVOLUTE:
      case urdf::Joint::CONTINUOUS: {
        out << pad << "  <joint name=\"" << joint->name << "\" type=\"hinge\" axis=\"" << vec(toEigen(joint->axis).normalized())
            << "\"";
        if (joint->type == urdf::Joint::REVOLUTE && joint->limits) {
          out << " limited=\"true\" range=\"" << num(joint->limits->lower) << " " << num(joint->limits->upper) << "\"";
        }
        out << "/>\n";
        break;
      }
      default:
        throw SimError("URDF joint '" + joint->name + "': only fixed, revolute and continuous joints are simulated");
    }
  }
  if (link.inertial && link.inertial->mass > 0.0) {
    const auto& I = *link.inertial;
    // MJCF takes fullinertia in the body frame (no quat with it): rotate the URDF's inertial-frame tensor.
    Eigen::Matrix3d tensor;
    tensor << I.ixx, I.ixy, I.ixz, I.ixy, I.iyy, I.iyz, I.ixz, I.iyz, I.izz;
    const Eigen::Matrix3d Rin = toEigen(I.origin.rotation).toRotationMatrix();
    tensor = Rin * tensor * Rin.transpose();
    out << pad << "  <inertial pos=\"" << vec(toEigen(I.origin.position)) << "\" mass=\"" << num(I.mass) << "\" fullinertia=\""
        << num(tensor(0, 0)) << " " << num(tensor(1, 1)) << " " << num(tensor(2, 2)) << " " << num(tensor(0, 1)) << " "
        << num(tensor(0, 2)) << " " << num(tensor(1, 2)) << "\"/>\n";
  }
  for (const auto& visual : link.visual_array) {
    if (!visual || !visual->geometry) continue;
    const Eigen::Vector3d gpos = toEigen(visual->origin.position);
    const Eigen::Quaterniond grot = toEigen(visual->origin.rotation);
    std::string type, size;
    switch (visual->geometry->type) {
      case urdf::Geometry::SPHERE:
        type = "sphere";
        size = num(static_cast<const urdf::Sphere&>(*visual->geometry).radius);
        break;
      case urdf::Geometry::BOX: {
        const auto& d = static_cast<const urdf::Box&>(*visual->geometry).dim;
        type = "box";
        size = num(d.x / 2) + " " + num(d.y / 2) + " " + num(d.z / 2);
        break;
      }
      case urdf::Geometry::CYLINDER: {
        const auto& c = static_cast<const urdf::Cylinder&>(*visual->geometry);
        type = "cylinder";
        size = num(c.radius) + " " + num(c.length / 2);
        break;
      }
      default:
        throw SimError("URDF link '" + link.name + "': mesh visuals are not supported by the simulator");
    }
    Eigen::Vector4d rgba(0.6, 0.6, 0.6, 1.0);
    if (visual->material) {
      const auto& c = visual->material->color;
      rgba << c.r, c.g, c.b, c.a;
    }
    out << pad << "  <geom type=\"" << type << "\" size=\"" << size << "\" pos=\"" << vec(gpos) << "\" quat=\""
        << quat(grot) << "\" rgba=\"" << num(rgba[0]) << " " << num(rgba[1]) << " " << num(rgba[2]) << " " << num(rgba[3])
        << "\" group=\"" << kGroupRobot << "\" contype=\"0\" conaffinity=\"0\" material=\"robot\"/>\n";
  }
  if (link.name == spec.scope.link_optical) {
    // MuJoCo cameras look along −z with y up; the optical frame is OpenCV (z forward, y down): π about x.
    out << pad << "  <camera name=\"endoscope\" pos=\"0 0 0\" quat=\"0 1 0 0\" fovy=\"" << num(spec.endoscope_fovy_deg)
        << "\"/>\n";
    // The scope's own light: a wide spot at the tip along the optical axis, falling off with distance.
    const double k = spec.light_intensity;
    out << pad << "  <light name=\"scope_light\" pos=\"0 0 0.001\" dir=\"0 0 1\" directional=\"false\" castshadow=\"false\""
        << " cutoff=\"85\" exponent=\"2\" attenuation=\"0.05 0 60\" ambient=\"" << num(0.02 * k) << " " << num(0.015 * k)
        << " " << num(0.015 * k) << "\" diffuse=\"" << num(1.5 * k) << " " << num(1.45 * k) << " " << num(1.4 * k)
        << "\" specular=\"" << num(0.25 * k) << " " << num(0.25 * k) << " " << num(0.25 * k) << "\"/>\n";
    if (!spec.field_stop_mask_hole.empty()) {
      out << pad << "  <geom name=\"field_stop_mask\" type=\"mesh\" mesh=\"field_stop_mask\" rgba=\"0 0 0 1\" group=\""
          << kGroupFieldStopMask << "\" contype=\"0\" conaffinity=\"0\"/>\n";
    }
  }
  for (const auto& child : link.child_links) {
    if (!child) continue;
    if (!excluded(*child, spec, excluded_tips)) emitLink(out, *child, spec, excluded_tips, indent + 2, below_mount);
  }
  below_mount = restore_mount;
  out << pad << "</body>\n";
}

// ---------------------------------------------------------------- phantom meshes

struct Mesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector2d> uv;
  std::vector<std::array<int, 3>> faces;
};

/// A (nu+1) × (nv+1) grid of f(u, v), u, v ∈ [0, 1]; faces wound so the normal is ∂f/∂u × ∂f/∂v
/// (flip = the opposite), texture coordinates (u, v) × uv_scale.
Mesh gridMesh(int nu, int nv, const std::function<Eigen::Vector3d(double, double)>& f, Eigen::Vector2d uv_scale,
              bool flip) {
  Mesh mesh;
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) {
      const double u = static_cast<double>(i) / nu, v = static_cast<double>(j) / nv;
      mesh.vertices.push_back(f(u, v));
      mesh.uv.emplace_back(u * uv_scale.x(), v * uv_scale.y());
    }
  auto id = [nu](int i, int j) { return j * (nu + 1) + i; };
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const int a = id(i, j), b = id(i + 1, j), c = id(i, j + 1), d = id(i + 1, j + 1);
      if (!flip) {
        mesh.faces.push_back({a, b, d});
        mesh.faces.push_back({a, d, c});
      } else {
        mesh.faces.push_back({a, d, b});
        mesh.faces.push_back({a, c, d});
      }
    }
  return mesh;
}

/// Closes a surface into a thin shell (a copy offset by −thickness along z, opposite winding, and
/// no side faces), so MuJoCo's mesh compiler finds a positive volume. Only the top is ever seen.
void thicken(Mesh& mesh, const Eigen::Vector3d& offset) {
  const int n = static_cast<int>(mesh.vertices.size());
  const std::size_t nf = mesh.faces.size();
  for (int i = 0; i < n; ++i) {
    mesh.vertices.push_back(mesh.vertices[static_cast<std::size_t>(i)] + offset);
    mesh.uv.push_back(mesh.uv[static_cast<std::size_t>(i)]);
  }
  for (std::size_t k = 0; k < nf; ++k) {
    const auto f = mesh.faces[k];
    mesh.faces.push_back({f[0] + n, f[2] + n, f[1] + n});
  }
}

void emitMesh(std::ostringstream& out, const std::string& name, const Mesh& mesh) {
  out << "    <mesh name=\"" << name << "\" vertex=\"";
  char buffer[64];
  for (const auto& v : mesh.vertices) {
    std::snprintf(buffer, sizeof buffer, "%.5f %.5f %.5f ", v.x(), v.y(), v.z());
    out << buffer;
  }
  out << "\" texcoord=\"";
  for (const auto& t : mesh.uv) {
    std::snprintf(buffer, sizeof buffer, "%.5f %.5f ", t.x(), t.y());
    out << buffer;
  }
  out << "\" face=\"";
  for (const auto& f : mesh.faces) out << f[0] << ' ' << f[1] << ' ' << f[2] << ' ';
  out << "\"/>\n";
}

// Phantom frame: origin at the trocar, z up, x the horizontal direction the scope points into.
// The cavity (a pelvic trainer's inside) spans x ∈ [x0, x1], y ∈ [−w, w].
constexpr double kX0 = -0.09, kX1 = 0.31, kHalfWidth = 0.16;
constexpr double kCentreX = 0.11;
constexpr double kFloorDepth = 0.125;  // mean floor below the trocar
// The texture spans (x1 − x0) / repeat = 0.13 m of tissue: ~0.13 mm per texel at 1024 px, fine enough for
// a close-up at 3–6 cm; the period is wider than any close-up view.
constexpr double kTextureRepeat = 3.0;

/// The body wall's inner surface: a shallow dome through the trocar (z = 0 at the origin).
double ceilingHeight(double x, double y) {
  const double a = 0.03;
  auto dome = [a](double px, double py) {
    return a * (1.0 - std::pow((px - kCentreX) / 0.26, 2) - std::pow(py / 0.21, 2));
  };
  return dome(x, y) - dome(0.0, 0.0);
}

/// The organ floor: a slope, two organ lobes, mucosal folds whose direction turns across the field,
/// and small undulations. Depth varies by about 6 cm: the planar-scene assumption is tested, not given.
double floorHeight(double x, double y) {
  double z = -kFloorDepth + 0.03 * (x - kCentreX) / 0.2 - 0.01 * y / 0.16;
  auto lobe = [&](double cx, double cy, double sx, double sy, double h) {
    return h * std::exp(-0.5 * (std::pow((x - cx) / sx, 2) + std::pow((y - cy) / sy, 2)));
  };
  z += lobe(0.23, 0.085, 0.06, 0.05, 0.032);   // a liver-like lobe
  z += lobe(0.04, -0.10, 0.05, 0.04, 0.022);
  z -= lobe(0.15, -0.02, 0.04, 0.05, 0.012);   // a shallow recess
  const double angle = 0.6 + 1.8 * x + 0.9 * y;
  const double fold_coordinate = x * std::cos(angle) + y * std::sin(angle);
  z += 0.0045 * std::sin(2 * kPi * fold_coordinate / 0.038) * (0.6 + 0.4 * std::sin(9.0 * x + 3.0 * y));
  z += 0.0025 * std::sin(2 * kPi * x / 0.017 + 4.0 * std::sin(23.0 * y)) * std::cos(2 * kPi * y / 0.05);
  // Rise towards the walls so the floor meets them.
  const double ex = std::max({0.0, (kX0 + 0.04 - x) / 0.04, (x - (kX1 - 0.04)) / 0.04});
  const double ey = std::max(0.0, (std::abs(y) - (kHalfWidth - 0.04)) / 0.04);
  z += 0.025 * (ex * ex + ey * ey);
  return z;
}

/// The colon tube's centre line, s ∈ [0, 1], and its radius (haustral folds).
Eigen::Vector3d colonCentre(double s) {
  const double x = kX0 + 0.02 + s * (kX1 - kX0 - 0.04);
  const double y = -0.035 + 0.07 * std::sin(2 * kPi * (1.1 * s + 0.1));
  const double r = 0.015;
  return {x, y, floorHeight(x, y) + 0.7 * r};
}
double colonRadius(double s) { return 0.015 * (1.0 + 0.12 * std::sin(2 * kPi * 16.0 * s)); }

Mesh colonMesh() {
  const int segments = 160, around = 24;
  auto f = [](double s, double t) {
    const double h = 1e-3;
    const Eigen::Vector3d c = colonCentre(s);
    const Eigen::Vector3d tangent = (colonCentre(std::min(1.0, s + h)) - colonCentre(std::max(0.0, s - h))).normalized();
    Eigen::Vector3d n = Eigen::Vector3d::UnitZ() - tangent.z() * tangent;
    n.normalize();
    const Eigen::Vector3d b = tangent.cross(n);
    const double phi = 2 * kPi * t;
    return Eigen::Vector3d(c + colonRadius(s) * (std::cos(phi) * n + std::sin(phi) * b));
  };
  // u along the tube, v around it: ∂u × ∂v points outwards for this parametrisation (flip = false
  // would point inwards), checked by the sign of (∂u × ∂v) · radial.
  // Texture scale as on the floor: the tube is ~0.4 m long and ~0.1 m around.
  Mesh mesh = gridMesh(segments, around, f, {kTextureRepeat, kTextureRepeat * 0.25}, true);
  return mesh;
}

Eigen::Matrix3d lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  // MuJoCo camera axes: x right, y up, looking along −z.
  const Eigen::Vector3d back = (eye - target).normalized();
  const Eigen::Vector3d right = up.cross(back).normalized();
  Eigen::Matrix3d R;
  R.col(0) = right;
  R.col(1) = back.cross(right);
  R.col(2) = back;
  return R;
}

}  // namespace

std::string buildMjcf(const SceneSpec& spec, SceneLayout& layout) {
  const urdf::ModelInterfaceSharedPtr urdf_model = urdf::parseURDFFile(spec.urdf_path);
  if (!urdf_model) throw SimError("cannot parse URDF '" + spec.urdf_path + "'");
  const urdf::LinkConstSharedPtr root = urdf_model->getRoot();
  if (!root) throw SimError("URDF '" + spec.urdf_path + "' has no root link");
  std::vector<std::string> excluded_tips;
  for (const auto& other : {robot::tiltEndoscope(), robot::straightEndoscope()}) {
    if (other.link_optical != spec.scope.link_optical) excluded_tips.push_back(other.link_optical);
  }
  if (!urdf_model->getLink(spec.scope.link_optical)) {
    throw SimError("URDF '" + spec.urdf_path + "' has no link '" + spec.scope.link_optical + "'");
  }

  // The phantom frame: heading of the scope's horizontal direction at the start configuration.
  const Eigen::Vector3d axis = spec.scope_axis_world.normalized();
  layout.heading_rad = std::atan2(axis.y(), axis.x());
  const Eigen::Isometry3d T_world_phantom =
      Eigen::Translation3d(spec.p_trocar_world) * Eigen::AngleAxisd(layout.heading_rad, Eigen::Vector3d::UnitZ());
  // Instrument ports lateral to the scope, aimed at the middle of the field.
  for (int k = 0; k < 2; ++k) {
    const double side = k == 0 ? 1.0 : -1.0;
    const double px = 0.045, py = side * 0.105;
    layout.port_phantom[static_cast<std::size_t>(k)] = Eigen::Vector3d(px, py, ceilingHeight(px, py));
    const Eigen::Vector3d target(0.125, -side * 0.012, -0.105);
    layout.instrument_axis_phantom[static_cast<std::size_t>(k)] =
        (target - layout.port_phantom[static_cast<std::size_t>(k)]).normalized();
  }

  std::ostringstream out;
  out << "<mujoco model=\"pivot_" << urdf_model->getName() << "_" << spec.scope.name << "\">\n";
  out << "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n";
  out << "  <option timestep=\"0.001\" gravity=\"0 0 -9.81\"/>\n";
  out << "  <statistic extent=\"2\" center=\"0.5 0 0.3\"/>\n";
  out << "  <visual>\n"
      << "    <global offwidth=\"" << spec.offscreen_width << "\" offheight=\"" << spec.offscreen_height << "\"/>\n"
      << "    <quality shadowsize=\"0\" offsamples=\"0\"/>\n"
      << "    <map znear=\"0.001\" zfar=\"3\"/>\n"
      << "    <headlight active=\"0\" ambient=\"0 0 0\" diffuse=\"0 0 0\" specular=\"0 0 0\"/>\n"
      << "  </visual>\n";
  out << "  <asset>\n";
  out << "    <texture name=\"tissue\" type=\"2d\" builtin=\"flat\" width=\"" << spec.texture_size << "\" height=\""
      << spec.texture_size << "\" rgb1=\"0.8 0.4 0.4\" rgb2=\"0.8 0.4 0.4\"/>\n";
  out << "    <texture name=\"floor\" type=\"2d\" builtin=\"checker\" width=\"256\" height=\"256\" rgb1=\"0.32 0.34 0.36\""
         " rgb2=\"0.28 0.30 0.32\"/>\n";
  out << "    <material name=\"robot\" specular=\"0.4\" shininess=\"0.4\"/>\n";
  out << "    <material name=\"organ\" texture=\"tissue\" rgba=\"1 1 1 1\" specular=\"0.18\" shininess=\"0.35\"/>\n";
  out << "    <material name=\"colon\" texture=\"tissue\" rgba=\"1 0.86 0.84 1\" specular=\"0.3\" shininess=\"0.5\"/>\n";
  out << "    <material name=\"wall\" texture=\"tissue\" rgba=\"0.95 0.82 0.80 1\" specular=\"0.1\" shininess=\"0.2\"/>\n";
  out << "    <material name=\"room_floor\" texture=\"floor\" texrepeat=\"8 8\" specular=\"0.1\"/>\n";

  if (!spec.field_stop_mask_hole.empty()) {
    // A ring in the optical frame (the link's frame, z forward): inner vertices on the hole's rays, outer
    // ones on the same rays at slope field_stop_mask_outer; faces front-facing seen from the camera.
    Mesh ring;
    const double z = kFieldStopMaskDepth;
    const int k = static_cast<int>(spec.field_stop_mask_hole.size());
    for (const Eigen::Vector2d& ray : spec.field_stop_mask_hole) {
      const Eigen::Vector2d outer = ray * (spec.field_stop_mask_outer / ray.norm());
      ring.vertices.emplace_back(ray.x() * z, ray.y() * z, z);
      ring.vertices.emplace_back(outer.x() * z, outer.y() * z, z);
      ring.uv.emplace_back(0, 0);
      ring.uv.emplace_back(0, 0);
    }
    for (int i = 0; i < k; ++i) {
      const int a = 2 * i, b = 2 * ((i + 1) % k);
      ring.faces.push_back({a, b, b + 1});
      ring.faces.push_back({a, b + 1, a + 1});
    }
    thicken(ring, {0, 0, 0.0005});  // a positive volume for MuJoCo's mesh compiler; the far copy faces away
    emitMesh(out, "field_stop_mask", ring);
  }

  // Organ floor, the colon tube, the side walls and the body wall's inner face.
  Mesh floor = gridMesh(120, 96,
                        [](double u, double v) {
                          const double x = kX0 + u * (kX1 - kX0), y = -kHalfWidth + v * 2 * kHalfWidth;
                          return Eigen::Vector3d(x, y, floorHeight(x, y));
                        },
                        {kTextureRepeat, kTextureRepeat * 2 * kHalfWidth / (kX1 - kX0)}, false);
  // thicken(floor, {0, 0, -0.004});
  emitMesh(out, "organ_floor", floor);
  Mesh colon = colonMesh();
  emitMesh(out, "colon", colon);
  Mesh ceiling = gridMesh(60, 48,
                          [](double u, double v) {
                            const double x = kX0 + u * (kX1 - kX0), y = -kHalfWidth + v * 2 * kHalfWidth;
                            return Eigen::Vector3d(x, y, ceilingHeight(x, y));
                          },
                          {kTextureRepeat, kTextureRepeat * 2 * kHalfWidth / (kX1 - kX0)}, true);
  // thicken(ceiling, {0, 0, 0.004});
  emitMesh(out, "ceiling", ceiling);
  // Four side walls from the floor edge up to the ceiling edge, facing inwards.
  const std::array<std::array<Eigen::Vector2d, 2>, 4> edges = {{
      {{{kX0, -kHalfWidth}, {kX1, -kHalfWidth}}},
      {{{kX1, -kHalfWidth}, {kX1, kHalfWidth}}},
      {{{kX1, kHalfWidth}, {kX0, kHalfWidth}}},
      {{{kX0, kHalfWidth}, {kX0, -kHalfWidth}}},
  }};
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const Eigen::Vector2d a = edges[k][0], b = edges[k][1];
    const double length = (b - a).norm();
    Mesh wall = gridMesh(40, 12,
                         [a, b](double u, double v) {
                           const Eigen::Vector2d p = a + u * (b - a);
                           const double z0 = floorHeight(p.x(), p.y()) - 0.01, z1 = ceilingHeight(p.x(), p.y()) + 0.005;
                           return Eigen::Vector3d(p.x(), p.y(), z0 + v * (z1 - z0));
                         },
                         {kTextureRepeat * length / (kX1 - kX0), kTextureRepeat * 0.15 / (kX1 - kX0)}, true);
    // Outward-facing offset for the shell.
    const Eigen::Vector2d d = (b - a).normalized();
    thicken(wall, Eigen::Vector3d(d.y(), -d.x(), 0) * 0.004);
    emitMesh(out, "wall_" + std::to_string(k), wall);
  }
  out << "  </asset>\n";

  out << "  <worldbody>\n";
  out << "    <light name=\"room_key\" directional=\"true\" pos=\"0 0 3\" dir=\"-0.3 0.2 -1\" diffuse=\"0.7 0.7 0.7\""
         " specular=\"0.2 0.2 0.2\" castshadow=\"false\"/>\n";
  out << "    <light name=\"room_fill\" directional=\"true\" pos=\"0 0 3\" dir=\"0.5 -0.6 -0.4\" diffuse=\"0.35 0.35 0.38\""
         " specular=\"0 0 0\" castshadow=\"false\"/>\n";
  const double table_top = spec.p_trocar_world.z() - kFloorDepth - 0.05;
  const double room_floor = std::min(-0.6, table_top - 0.7);
  out << "    <geom name=\"room_floor\" type=\"plane\" size=\"4 4 0.1\" pos=\"0 0 " << num(room_floor)
      << "\" material=\"room_floor\" group=\"" << kGroupOverviewOnly << "\" contype=\"0\" conaffinity=\"0\"/>\n";
  out << "    <geom name=\"robot_pedestal\" type=\"cylinder\" size=\"0.12 " << num(-room_floor / 2) << "\" pos=\"0 0 "
      << num(room_floor / 2) << "\" rgba=\"0.25 0.26 0.28 1\" group=\"" << kGroupOverviewOnly
      << "\" contype=\"0\" conaffinity=\"0\"/>\n";

  // The robot, from the URDF's root link (its world link maps to MuJoCo's world body).
  bool below_mount = false;
  for (const auto& child : root->child_links) {
    if (!excluded(*child, spec, excluded_tips)) emitLink(out, *child, spec, excluded_tips, 4, below_mount);
  }

  // The phantom: a mocap body so it can be repositioned about the trocar.
  const Eigen::Quaterniond q_phantom(T_world_phantom.linear());
  out << "    <body name=\"phantom\" mocap=\"true\" pos=\"" << vec(T_world_phantom.translation()) << "\" quat=\""
      << quat(q_phantom) << "\">\n";
  out << "      <geom name=\"ceiling\" type=\"mesh\" mesh=\"ceiling\" material=\"wall\" group=\"" << kGroupEndoscopeOnly
      << "\" contype=\"0\" conaffinity=\"0\"/>\n";
  for (int k = 0; k < 4; ++k) {
    out << "      <geom name=\"wall_" << k << "\" type=\"mesh\" mesh=\"wall_" << k
        << "\" material=\"wall\" contype=\"0\" conaffinity=\"0\"/>\n";
  }
  // Trainer shell (seen from outside only) and a translucent body wall for the overview.
  const double shell_bottom = -kFloorDepth - 0.05, shell_top = 0.005;
  const double sx = (kX1 - kX0) / 2 + 0.015, sy = kHalfWidth + 0.015, cx = (kX0 + kX1) / 2;
  const double sz = (shell_top - shell_bottom) / 2, cz = (shell_top + shell_bottom) / 2;
  const std::string shell = "rgba=\"0.16 0.17 0.19 1\" group=\"" + std::to_string(kGroupOverviewOnly) +
                            "\" contype=\"0\" conaffinity=\"0\"";
  out << "      <geom name=\"shell_front\" type=\"box\" size=\"0.005 " << num(sy) << " " << num(sz) << "\" pos=\""
      << num(cx + sx) << " 0 " << num(cz) << "\" " << shell << "/>\n";
  out << "      <geom name=\"shell_back\" type=\"box\" size=\"0.005 " << num(sy) << " " << num(sz) << "\" pos=\""
      << num(cx - sx) << " 0 " << num(cz) << "\" " << shell << "/>\n";
  out << "      <geom name=\"shell_left\" type=\"box\" size=\"" << num(sx) << " 0.005 " << num(sz) << "\" pos=\"" << num(cx)
      << " " << num(sy) << " " << num(cz) << "\" " << shell << "/>\n";
  out << "      <geom name=\"shell_right\" type=\"box\" size=\"" << num(sx) << " 0.005 " << num(sz) << "\" pos=\"" << num(cx)
      << " " << num(-sy) << " " << num(cz) << "\" " << shell << "/>\n";
  out << "      <geom name=\"shell_bottom\" type=\"box\" size=\"" << num(sx) << " " << num(sy) << " 0.005\" pos=\"" << num(cx)
      << " 0 " << num(shell_bottom) << "\" " << shell << "/>\n";
  out << "      <geom name=\"body_wall_overview\" type=\"box\" size=\"" << num(sx) << " " << num(sy) << " 0.003\" pos=\""
      << num(cx) << " 0 " << num(shell_top) << "\" rgba=\"0.93 0.72 0.62 0.35\" group=\"" << kGroupOverviewOnly
      << "\" contype=\"0\" conaffinity=\"0\"/>\n";
  // Trocar cannulas: the scope's along its start axis, the instruments' along their nominal axes.
  const Eigen::Vector3d axis_phantom = T_world_phantom.linear().transpose() * axis;
  auto cannula = [&](const std::string& name, const Eigen::Vector3d& at, const Eigen::Vector3d& dir) {
    const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), dir);
    const Eigen::Vector3d centre = at - 0.012 * dir;  // 5 mm inside, 29 mm outside
    out << "      <geom name=\"" << name << "\" type=\"cylinder\" size=\"0.0068 0.017\" pos=\"" << vec(centre) << "\" quat=\""
        << quat(q) << "\" rgba=\"0.85 0.87 0.9 1\" material=\"robot\" contype=\"0\" conaffinity=\"0\"/>\n";
  };
  cannula("trocar_scope", Eigen::Vector3d::Zero(), axis_phantom);
  cannula("trocar_instrument_0", layout.port_phantom[0], layout.instrument_axis_phantom[0]);
  cannula("trocar_instrument_1", layout.port_phantom[1], layout.instrument_axis_phantom[1]);
  out << "    </body>\n";
  // The organs: their own mocap body (the phantom's frame plus the organs' breathing motion).
  out << "    <body name=\"organs\" mocap=\"true\" pos=\"" << vec(T_world_phantom.translation()) << "\" quat=\""
      << quat(q_phantom) << "\">\n";
  out << "      <geom name=\"organ_floor\" type=\"mesh\" mesh=\"organ_floor\" material=\"organ\" contype=\"0\" conaffinity=\"0\"/>\n";
  out << "      <geom name=\"colon\" type=\"mesh\" mesh=\"colon\" material=\"colon\" contype=\"0\" conaffinity=\"0\"/>\n";
  out << "    </body>\n";
  out << "    <geom name=\"table\" type=\"box\" size=\"0.35 0.30 0.02\" pos=\""
      << vec(T_world_phantom * Eigen::Vector3d(cx, 0, shell_bottom - 0.025)) << "\" quat=\"" << quat(q_phantom)
      << "\" rgba=\"0.55 0.56 0.6 1\" group=\"" << kGroupOverviewOnly << "\" contype=\"0\" conaffinity=\"0\"/>\n";

  // Instruments: mocap bodies with the frame at the tip, z along the shaft into the body.
  const double L = layout.instrument_length;
  for (int k = 0; k < 2; ++k) {
    out << "    <body name=\"instrument_" << k << "\" mocap=\"true\" pos=\"0 0 -5\">\n";
    out << "      <geom type=\"cylinder\" size=\"0.0025 " << num(L / 2) << "\" pos=\"0 0 " << num(-L / 2 - 0.012)
        << "\" rgba=\"0.07 0.07 0.08 1\" material=\"robot\" contype=\"0\" conaffinity=\"0\"/>\n";
    out << "      <geom type=\"cylinder\" size=\"0.0026 0.004\" pos=\"0 0 -0.008\" rgba=\"0.7 0.72 0.75 1\" material=\"robot\""
           " contype=\"0\" conaffinity=\"0\"/>\n";
    out << "      <geom type=\"box\" size=\"0.0009 0.0022 0.007\" pos=\"0.0014 0 -0.001\" euler=\"0 0.18 0\""
           " rgba=\"0.72 0.74 0.77 1\" material=\"robot\" contype=\"0\" conaffinity=\"0\"/>\n";
    out << "      <geom type=\"box\" size=\"0.0009 0.0022 0.007\" pos=\"-0.0014 0 -0.001\" euler=\"0 -0.18 0\""
           " rgba=\"0.72 0.74 0.77 1\" material=\"robot\" contype=\"0\" conaffinity=\"0\"/>\n";
    out << "      <geom type=\"box\" size=\"0.012 0.02 0.05\" pos=\"0 0 " << num(-L - 0.06)
        << "\" rgba=\"0.2 0.2 0.22 1\" contype=\"0\" conaffinity=\"0\"/>\n";
    out << "    </body>\n";
  }

  // Overview camera: beside the arm, looking at the arm and the phantom.
  const Eigen::Vector3d look_target = 0.5 * (spec.p_trocar_world + Eigen::Vector3d(0.2, 0.0, 0.55));
  const Eigen::Vector3d eye = look_target + Eigen::Vector3d(1.1, -1.45, 0.75);
  const Eigen::Matrix3d R_cam = lookAt(eye, look_target, Eigen::Vector3d::UnitZ());
  out << "    <camera name=\"overview\" pos=\"" << vec(eye) << "\" xyaxes=\"" << vec(R_cam.col(0)) << " " << vec(R_cam.col(1))
      << "\" fovy=\"42\"/>\n";
  out << "  </worldbody>\n";
  out << "</mujoco>\n";
  return out.str();
}

}  // namespace pivot::sim::detail
