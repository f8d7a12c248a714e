#pragma once
/// The simulated tunnel and what is in it, in the tunnel frame T (frames.md: origin at the centre of the
/// first surveyed target, X right, Y along the axis toward the cutting face, Z up), and the machine's
/// own body in the body frame B. Rays are cast analytically against planes, cylinders, spheres and
/// boxes; a cast allocates nothing.
///
/// The cross-section in T: side walls at x = +-width/2, floor at z = roof_above_target - height, and
/// either a flat roof at z = roof_above_target or an arch: a circular segment through the wall tops
/// (spring line `arch_rise_m` below the crown) and the crown at z = roof_above_target above x = 0.
/// Walls and roof are rock behind a welded mesh with bolt plates; their relief is a deterministic
/// function of the surface point (seeded value noise), applied along the ray as a depth behind the
/// mesh surface.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace rhpos::sim {

enum class Material : uint8_t {
  kNone, kRock, kMesh, kBoltPlate, kFloor, kFace, kDuct, kCable, kTarget, kWire, kPerson, kHelmet,
  kLookAlike, kMachine,
};
const char* to_string(Material m);

constexpr double kNever = std::numeric_limits<double>::infinity();

struct Hit {
  double range_m = kNever;  ///< along the unit direction; kNever when nothing was hit
  Material material = Material::kNone;
  int object = -1;          ///< index of the sphere (targets first) for kTarget/kLookAlike/kHelmet, else -1
};

/// A sphere, or its cap above `cap_min_dz_m` (relative to the centre) for a helmet.
struct Sphere {
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
  double radius_m = 0.15;
  double cap_min_dz_m = -kNever;
  Material material = Material::kTarget;
  double t_on_s = -kNever, t_off_s = kNever;  ///< present in [t_on, t_off)
  int target_id = 0;                           ///< surveyed id for targets, 0 otherwise
  double moved_at_s = kNever;                  ///< from this time the sphere sits moved_by_m away
  Eigen::Vector3d moved_by_m = Eigen::Vector3d::Zero();
};

/// A cylinder along the tunnel axis (duct, cable bundle): axis at (x, z), all of the tunnel's length.
struct AxialCylinder {
  double x_m = 0, z_m = 0, radius_m = 0.4;
  Material material = Material::kDuct;
};

/// A vertical cylinder (target wire, a person's body) between z0 and z1.
struct VerticalCylinder {
  double x_m = 0, y_m = 0, radius_m = 0.002, z0_m = 0, z1_m = 0;
  Material material = Material::kWire;
  double t_on_s = -kNever, t_off_s = kNever;
};

struct Box {
  Eigen::Vector3d min_m = Eigen::Vector3d::Zero(), max_m = Eigen::Vector3d::Zero();
  Material material = Material::kMachine;
};

struct TunnelShape {
  double width_m = 5.0;
  double height_m = 3.6;
  double roof_above_target_m = 0.45;  ///< the first target's centre hangs this far below the roof (crown)
  double arch_rise_m = 0;             ///< crown above the wall tops; 0: a flat roof
  double back_y_m = -80;              ///< the tunnel behind the target is open to beyond max range
  double face_y_m = 30;               ///< the cutting face
  double relief_m = 0.04;             ///< rock lies 0.01 .. 0.01 + relief behind the mesh plane
  bool mesh = true;                   ///< welded mesh on roof and upper walls
  double mesh_spacing_m = 0.1;
  double mesh_wire_m = 0.006;
  double mesh_lowest_m = 1.6;         ///< the mesh covers the walls down to this height above the floor
  bool bolts = true;
  double bolt_spacing_m = 1.0;        ///< along the tunnel
  double bolt_plate_m = 0.15;         ///< square plate side
  double bolt_proud_m = 0.012;        ///< in front of the mesh plane

  double roof_z() const { return roof_above_target_m; }  ///< the flat roof, or the arch's crown
  double floor_z() const { return roof_above_target_m - height_m; }
  double wall_x() const { return 0.5 * width_m; }
  bool arched() const { return arch_rise_m > 0; }
  /// Top of the side walls (the arch's spring line); the roof height for a flat roof.
  double wall_top_z() const { return roof_z() - std::max(0.0, arch_rise_m); }
  /// Radius of the arch's circle, (w^2/4 + rise^2) / (2 rise); its centre is at x = 0, z = arch_centre_z().
  double arch_radius_m() const {
    const double h = wall_x(), r = arch_rise_m;
    return r > 0 ? (h * h + r * r) / (2.0 * r) : kNever;
  }
  double arch_centre_z() const { return roof_z() - arch_radius_m(); }
  /// Height of the roof's surface (mesh plane) above x, for |x| <= width / 2.
  double roof_z_at(double x_m) const {
    if (!arched()) return roof_z();
    const double R = arch_radius_m();
    return arch_centre_z() + std::sqrt(std::max(0.0, R * R - x_m * x_m));
  }
};

/// A piece of a roadway's axis in plan, a line (curvature 0) or a circular arc, with its chainage
/// span: the side walls of a curved roadway run parallel to these (frames.md's T, bearing from +Y
/// toward +X, curvature positive curving right).
struct AxisPiece {
  double s0_m = 0, s1_m = 0;
  Eigen::Vector2d p0_m = Eigen::Vector2d::Zero();
  double bearing0_rad = 0;
  double curvature_per_m = 0;
  Eigen::Vector2d bound_centre_m = Eigen::Vector2d::Zero();  ///< a circle in plan around the piece's walls
  double bound_radius_m = 0;
};

/// Everything fixed in the tunnel, plus objects that come and go (targets taken down, a person).
class World {
 public:
  World() = default;
  World(const TunnelShape& shape, uint64_t relief_seed) : shape_(shape), relief_seed_(relief_seed) {}

  const TunnelShape& shape() const { return shape_; }
  TunnelShape& shape() { return shape_; }

  /// Targets first (their index is their order in the survey), then other spheres.
  std::vector<Sphere> spheres;
  std::vector<AxialCylinder> axial_cylinders;
  std::vector<VerticalCylinder> vertical_cylinders;

  /// Adds a surveyed target with its wire up to the roof.
  void add_target(const Eigen::Vector3d& centre_T_m, double radius_m, int target_id, double t_on_s, double t_off_s);
  /// A person standing on the floor at (x, y): body cylinder, head, and a helmet cap of `helmet_radius_m`.
  void add_person(double x_m, double y_m, double t_on_s, double t_off_s, double helmet_radius_m = 0.14);

  /// A roadway curving in plan: from now on the side walls (at +-width/2 from the axis) follow
  /// `pieces` in chainage order instead of the planes x = +-width/2, the tunnel is open behind the
  /// first piece's start, and the face stands across the axis at `face_chainage_m`. Roof and floor
  /// stay level and flat (an arch is not supported on a curve).
  void set_curved_axis(std::vector<AxisPiece> pieces, double face_chainage_m);
  bool curved() const { return !pieces_.empty(); }

  /// The nearest hit along `dir` (unit vector, T) from `origin` (inside the tunnel) at time `t_s`.
  Hit cast(const Eigen::Vector3d& origin_T_m, const Eigen::Vector3d& dir_T, double t_s) const;

  /// Depth of the surface behind the mesh plane at a roof or wall point (u along the tunnel, v across),
  /// and what is there: mesh wire, bolt plate or rock. `surface` 0 roof, 1 left wall, 2 right wall.
  double relief_depth_m(int surface, double u_m, double v_m, Material& material) const;

 private:
  double value_noise(double u, double v, uint64_t salt) const;
  /// The curved roadway's exit of a ray (walls, face, open back); fills `best` when nearer.
  void cast_curved_walls(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_limit, Hit& best) const;

  TunnelShape shape_;
  std::vector<AxisPiece> pieces_;
  double face_chainage_m_ = 0;
  uint64_t relief_seed_ = 1;
};

/// The machine's own body in B (boxes), for the self-returns of the units on its roof plate.
struct MachineBody {
  std::vector<Box> boxes;
  Box bounds;  ///< encloses every box; update_bounds() after changing them
  void update_bounds();
  /// The EBZ200S-like default: main frame and crawlers, the roof plate under the units, the cutting
  /// boom; all inside the rig's body mask ([-1.4, -5.2, -1.0] .. [1.4, 5.2, 0.85]).
  static MachineBody ebz200s();
  /// Nearest hit along `dir_B` from `origin_B_m` (outside the boxes); kNever when none.
  double cast(const Eigen::Vector3d& origin_B_m, const Eigen::Vector3d& dir_B) const;
};

/// Ray-primitive intersections: the distance along the unit direction, or kNever.
double intersect_sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Sphere& s);
double intersect_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Box& b);

}  // namespace rhpos::sim
