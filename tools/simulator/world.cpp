#include "tools/simulator/world.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::sim {

const char* to_string(Material m) {
  switch (m) {
    case Material::kNone: return "none";
    case Material::kRock: return "rock";
    case Material::kMesh: return "mesh";
    case Material::kBoltPlate: return "bolt plate";
    case Material::kFloor: return "floor";
    case Material::kFace: return "face";
    case Material::kDuct: return "duct";
    case Material::kCable: return "cable";
    case Material::kTarget: return "target";
    case Material::kWire: return "wire";
    case Material::kPerson: return "person";
    case Material::kHelmet: return "helmet";
    case Material::kLookAlike: return "look-alike";
    case Material::kMachine: return "machine";
  }
  return "?";
}

namespace {
constexpr double kMinT = 1e-6;

inline uint64_t mix(uint64_t x) {
  x ^= x >> 33;
  x *= 0xFF51AFD7ED558CCDull;
  x ^= x >> 33;
  x *= 0xC4CEB9FE1A85EC53ull;
  x ^= x >> 33;
  return x;
}

inline double smooth(double t) { return t * t * (3.0 - 2.0 * t); }

/// Distance of `x` to the nearest multiple of `spacing`.
inline double grid_distance(double x, double spacing) {
  const double r = x - spacing * std::floor(x / spacing + 0.5);
  return std::abs(r);
}

double intersect_vertical_cylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const VerticalCylinder& c) {
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a < 1e-15) return kNever;
  const double px = o.x() - c.x_m, py = o.y() - c.y_m;
  const double b = px * d.x() + py * d.y();
  const double cc = px * px + py * py - c.radius_m * c.radius_m;
  const double disc = b * b - a * cc;
  if (disc < 0) return kNever;
  const double sq = std::sqrt(disc);
  for (double t : {(-b - sq) / a, (-b + sq) / a}) {
    if (t <= kMinT) continue;
    const double z = o.z() + t * d.z();
    if (z >= c.z0_m && z <= c.z1_m) return t;
  }
  return kNever;
}

double intersect_axial_cylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const AxialCylinder& c) {
  const double a = d.x() * d.x() + d.z() * d.z();
  if (a < 1e-15) return kNever;
  const double px = o.x() - c.x_m, pz = o.z() - c.z_m;
  const double b = px * d.x() + pz * d.z();
  const double cc = px * px + pz * pz - c.radius_m * c.radius_m;
  const double disc = b * b - a * cc;
  if (disc < 0) return kNever;
  const double t = (-b - std::sqrt(disc)) / a;
  return t > kMinT ? t : kNever;
}
}  // namespace

double intersect_sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Sphere& s) {
  const Eigen::Vector3d oc = o - s.centre_m;
  const double b = oc.dot(d);
  const double c = oc.squaredNorm() - s.radius_m * s.radius_m;
  const double disc = b * b - c;
  if (disc < 0) return kNever;
  const double sq = std::sqrt(disc);
  for (double t : {-b - sq, -b + sq}) {
    if (t <= kMinT) continue;
    if (o.z() + t * d.z() - s.centre_m.z() >= s.cap_min_dz_m) return t;
  }
  return kNever;
}

double intersect_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Box& b) {
  double t0 = kMinT, t1 = kNever;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-15) {
      if (o[i] < b.min_m[i] || o[i] > b.max_m[i]) return kNever;
      continue;
    }
    const double inv = 1.0 / d[i];
    double ta = (b.min_m[i] - o[i]) * inv, tb = (b.max_m[i] - o[i]) * inv;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return kNever;
  }
  return t0;
}

void World::add_target(const Eigen::Vector3d& centre, double radius_m, int target_id, double t_on_s,
                       double t_off_s) {
  Sphere s;
  s.centre_m = centre;
  s.radius_m = radius_m;
  s.material = Material::kTarget;
  s.t_on_s = t_on_s;
  s.t_off_s = t_off_s;
  s.target_id = target_id;
  // Targets stay first so a hit's object index is the target's survey index.
  const auto first_other = std::find_if(spheres.begin(), spheres.end(),
                                        [](const Sphere& x) { return x.material != Material::kTarget; });
  spheres.insert(first_other, s);
  VerticalCylinder wire;
  wire.x_m = centre.x();
  wire.y_m = centre.y();
  wire.radius_m = 0.002;
  wire.z0_m = centre.z() + radius_m;
  wire.z1_m = shape_.roof_z();
  wire.material = Material::kWire;
  wire.t_on_s = t_on_s;
  wire.t_off_s = t_off_s;
  vertical_cylinders.push_back(wire);
}

void World::add_person(double x_m, double y_m, double t_on_s, double t_off_s, double helmet_radius_m) {
  const double floor = shape_.floor_z();
  VerticalCylinder body;
  body.x_m = x_m;
  body.y_m = y_m;
  body.radius_m = 0.2;
  body.z0_m = floor;
  body.z1_m = floor + 1.5;
  body.material = Material::kPerson;
  body.t_on_s = t_on_s;
  body.t_off_s = t_off_s;
  vertical_cylinders.push_back(body);
  Sphere head;
  head.centre_m = {x_m, y_m, floor + 1.6};
  head.radius_m = 0.1;
  head.material = Material::kPerson;
  head.t_on_s = t_on_s;
  head.t_off_s = t_off_s;
  spheres.push_back(head);
  Sphere helmet = head;
  helmet.centre_m.z() = floor + 1.62;
  helmet.radius_m = helmet_radius_m;
  helmet.cap_min_dz_m = 0.0;
  helmet.material = Material::kHelmet;
  spheres.push_back(helmet);
}

double World::value_noise(double u, double v, uint64_t salt) const {
  const double fu = std::floor(u), fv = std::floor(v);
  const int64_t iu = static_cast<int64_t>(fu), iv = static_cast<int64_t>(fv);
  const double tu = smooth(u - fu), tv = smooth(v - fv);
  auto lattice = [&](int64_t a, int64_t b) {
    const uint64_t h = mix(relief_seed_ ^ static_cast<uint64_t>(a) * 0x9E3779B97F4A7C15ull ^
                           static_cast<uint64_t>(b) * 0xC2B2AE3D27D4EB4Full ^ salt);
    return static_cast<double>(h >> 11) * 0x1.0p-53;
  };
  const double a = lattice(iu, iv), b = lattice(iu + 1, iv), c = lattice(iu, iv + 1), d = lattice(iu + 1, iv + 1);
  return (a + (b - a) * tu) + ((c + (d - c) * tu) - (a + (b - a) * tu)) * tv;
}

double World::relief_depth_m(int surface, double u, double v, Material& material) const {
  const TunnelShape& s = shape_;
  // Bolt plates: on the roof at five places across, on each wall at two heights below the roof.
  if (s.bolts) {
    const double half = 0.5 * s.bolt_plate_m;
    if (grid_distance(u - 0.5 * s.bolt_spacing_m, s.bolt_spacing_m) < half) {
      bool on = false;
      if (surface == 0) {
        on = grid_distance(v, 0.9) < half && std::abs(v) < 2.0;
      } else {
        const double below_roof = s.wall_top_z() - v;
        on = std::abs(below_roof - 0.6) < half || std::abs(below_roof - 1.4) < half;
      }
      if (on) {
        material = Material::kBoltPlate;
        return -s.bolt_proud_m;
      }
    }
  }
  const bool meshed = surface == 0 || v > s.floor_z() + s.mesh_lowest_m;
  if (s.mesh && meshed) {
    const double half = 0.5 * s.mesh_wire_m;
    if (grid_distance(u, s.mesh_spacing_m) < half || grid_distance(v, s.mesh_spacing_m) < half) {
      material = Material::kMesh;
      return 0.0;
    }
  }
  material = Material::kRock;
  const uint64_t salt = static_cast<uint64_t>(surface) * 0x1000193ull;
  const double n = 0.65 * value_noise(u * 2.0, v * 2.0, salt) + 0.35 * value_noise(u * 8.0, v * 8.0, salt + 7);
  return (meshed ? 0.01 : 0.0) + s.relief_m * n;
}

void World::set_curved_axis(std::vector<AxisPiece> pieces, double face_chainage_m) {
  pieces_ = std::move(pieces);
  face_chainage_m_ = face_chainage_m;
  // Bounds for the cast: a circle about the piece's chord midpoint through both ends of both walls.
  for (AxisPiece& pc : pieces_) {
    const double len = pc.s1_m - pc.s0_m, k = pc.curvature_per_m;
    const double b1 = pc.bearing0_rad + k * len;
    const Eigen::Vector2d end =
        k == 0 ? Eigen::Vector2d(pc.p0_m + len * Eigen::Vector2d(std::sin(pc.bearing0_rad), std::cos(pc.bearing0_rad)))
               : Eigen::Vector2d(pc.p0_m + Eigen::Vector2d(std::cos(pc.bearing0_rad) - std::cos(b1),
                                                           std::sin(b1) - std::sin(pc.bearing0_rad)) / k);
    pc.bound_centre_m = 0.5 * (pc.p0_m + end);
    // The arc bulges from its chord by at most its sagitta; the walls lie half the width off it.
    const double sagitta = std::abs(k) * len * len / 8.0;
    pc.bound_radius_m = 0.5 * (end - pc.p0_m).norm() + sagitta + shape_.wall_x() + 0.01;
  }
}

void World::cast_curved_walls(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_limit, Hit& best) const {
  const Eigen::Vector2d o2 = o.head<2>(), d2 = d.head<2>();
  double t_best = t_limit;
  int surface = -1;
  double u_best = 0;
  Eigen::Vector2d normal_best = Eigen::Vector2d::Zero();
  const double half = shape_.wall_x();
  const double a2 = d2.squaredNorm();
  for (const AxisPiece& pc : pieces_) {
    // Most pieces lie off the ray, or beyond the nearest hit so far: a circle test drops them.
    {
      const Eigen::Vector2d oc = o2 - pc.bound_centre_m;
      const double b = d2.dot(oc), c = oc.squaredNorm() - pc.bound_radius_m * pc.bound_radius_m;
      const double disc = b * b - a2 * c;
      if (a2 < 1e-15 || disc < 0) continue;
      const double root = std::sqrt(disc);
      if ((-b - root) / a2 >= t_best || (-b + root) / a2 <= kMinT) continue;
    }
    const Eigen::Vector2d tangent(std::sin(pc.bearing0_rad), std::cos(pc.bearing0_rad));
    const Eigen::Vector2d right(tangent.y(), -tangent.x());
    for (const double offset : {-half, half}) {
      auto consider = [&](double t, double s, const Eigen::Vector2d& n) {
        // A hit a hair beyond a piece's end is the next piece's: chainages meet within 1e-6 m.
        if (t > kMinT && t < t_best && s >= pc.s0_m - 1e-6 && s <= pc.s1_m + 1e-6) {
          t_best = t;
          surface = offset < 0 ? 1 : 2;
          u_best = s;
          normal_best = n;
        }
      };
      if (pc.curvature_per_m == 0) {
        const double dn = right.dot(d2);
        if (std::abs(dn) < 1e-15) continue;
        const double t = (offset - right.dot(o2 - pc.p0_m)) / dn;
        consider(t, pc.s0_m + tangent.dot(o2 + t * d2 - pc.p0_m), right);
      } else {
        const double k = pc.curvature_per_m;
        const Eigen::Vector2d centre = pc.p0_m + right / k;
        const double rho = std::abs(1.0 / k - offset);
        const Eigen::Vector2d oc = o2 - centre;
        const double a = d2.squaredNorm(), b = d2.dot(oc), c = oc.squaredNorm() - rho * rho;
        const double disc = b * b - a * c;
        if (a < 1e-15 || disc < 0) continue;
        const Eigen::Vector2d r0 = pc.p0_m - centre;
        for (const double sign : {-1.0, 1.0}) {
          const double t = (-b + sign * std::sqrt(disc)) / a;
          if (t <= kMinT || t >= t_best) continue;
          const Eigen::Vector2d r = o2 + t * d2 - centre;
          // The radius turns counter-clockwise by -k per metre of chainage.
          const double alpha = std::atan2(r0.x() * r.y() - r0.y() * r.x(), r0.dot(r));
          consider(t, pc.s0_m - alpha / k, r / r.norm());
        }
      }
    }
  }
  // The face across the axis, and the open back behind the first piece.
  auto axis_at = [](const AxisPiece& pc, double s, Eigen::Vector2d& point, Eigen::Vector2d& tangent) {
    const double ds = s - pc.s0_m, k = pc.curvature_per_m;
    const double b = pc.bearing0_rad + k * ds;
    tangent = {std::sin(b), std::cos(b)};
    if (k == 0) {
      point = pc.p0_m + ds * Eigen::Vector2d(std::sin(pc.bearing0_rad), std::cos(pc.bearing0_rad));
    } else {
      point = pc.p0_m + Eigen::Vector2d(std::cos(pc.bearing0_rad) - std::cos(b), std::sin(b) - std::sin(pc.bearing0_rad)) / k;
    }
  };
  Eigen::Vector2d point, tangent;
  const AxisPiece* face_piece = &pieces_.back();
  for (const AxisPiece& pc : pieces_)
    if (face_chainage_m_ <= pc.s1_m) {
      face_piece = &pc;
      break;
    }
  axis_at(*face_piece, std::clamp(face_chainage_m_, face_piece->s0_m, face_piece->s1_m), point, tangent);
  if (const double dt = tangent.dot(d2); dt > 1e-15) {
    const double t = tangent.dot(point - o2) / dt;
    if (t > kMinT && t < t_best) {
      Material m;
      const double depth = relief_depth_m(0, (o2 + t * d2 - point).dot(Eigen::Vector2d(tangent.y(), -tangent.x())) + 100.0,
                                          o.z() + t * d.z(), m);
      best = {t + depth / std::max(dt, 0.1), Material::kFace, -1};
      return;
    }
  }
  axis_at(pieces_.front(), pieces_.front().s0_m, point, tangent);
  if (const double dt = tangent.dot(d2); dt < -1e-15) {
    const double t = tangent.dot(point - o2) / dt;
    if (t > kMinT && t < t_best) {
      best = {};  // out of the open back: no return
      return;
    }
  }
  if (surface < 0) return;
  const double cos_incidence = std::abs(d2.dot(normal_best));
  Material m;
  const double depth = relief_depth_m(surface, u_best, o.z() + t_best * d.z(), m);
  best = {t_best + depth / std::max(cos_incidence, 0.1), m, -1};
}

Hit World::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_s) const {
  const TunnelShape& s = shape_;
  Hit best;
  // The tunnel is the inside of a box: the exit is the nearest bounding plane ahead. A curved
  // roadway keeps only its roof and floor from the box; its walls, face and back follow the axis.
  const bool curved = !pieces_.empty();
  const double lo[3] = {-s.wall_x(), s.back_y_m, s.floor_z()};
  const double hi[3] = {s.wall_x(), s.face_y_m, s.roof_z()};
  double t_exit = kNever;
  int axis = -1;
  bool positive = false;
  for (int i = curved ? 2 : 0; i < 3; ++i) {
    double t = kNever;
    if (d[i] > 1e-15) t = (hi[i] - o[i]) / d[i];
    else if (d[i] < -1e-15) t = (lo[i] - o[i]) / d[i];
    if (t < t_exit) {
      t_exit = t;
      axis = i;
      positive = d[i] > 0;
    }
  }
  if (axis >= 0 && t_exit > 0) {
    const Eigen::Vector3d p = o + t_exit * d;
    const double cos_incidence = std::abs(d[axis]);
    if (axis == 2 && !positive) {
      best = {t_exit, Material::kFloor, -1};
    } else if (axis == 1) {
      if (positive) {
        Material m;
        const double depth = relief_depth_m(0, p.x() + 100.0, p.z(), m);
        best = {t_exit + depth / std::max(cos_incidence, 0.1), Material::kFace, -1};
      }  // behind: the open tunnel, no return
    } else {
      const int surface = axis == 2 ? 0 : (positive ? 2 : 1);
      const double u = p.y();
      const double v = axis == 2 ? p.x() : p.z();
      Material m;
      const double depth = relief_depth_m(surface, u, v, m);
      // Relief along the ray: a depth behind the plane is depth / cos(incidence) farther, capped at
      // grazing incidence where the real relief would shadow itself.
      best = {t_exit + depth / std::max(cos_incidence, 0.1), m, -1};
    }
  }
  if (curved) cast_curved_walls(o, d, best.range_m, best);
  if (s.arched() && !curved) {
    // The arch is the inside of a circle about the tunnel axis: a ray from inside the tunnel leaves it
    // through the far root of the circle, when that point is on the upper half (the lower half of the
    // circle lies outside the walls). It comes before the box's roof or upper-wall exit and replaces it;
    // a later root means the box exit (floor, lower wall, face, open back) is the first one.
    const double R = s.arch_radius_m(), zc = s.arch_centre_z();
    const double a = d.x() * d.x() + d.z() * d.z();
    const double pz = o.z() - zc;
    const double b = o.x() * d.x() + pz * d.z();
    const double c = o.x() * o.x() + pz * pz - R * R;
    const double disc = b * b - a * c;
    if (a > 1e-15 && disc >= 0) {
      const double t = (-b + std::sqrt(disc)) / a;
      const Eigen::Vector3d p = o + t * d;
      if (t > kMinT && p.z() >= zc && t < t_exit) {
        const Eigen::Vector3d normal(p.x() / R, 0.0, (p.z() - zc) / R);
        const double cos_incidence = std::abs(d.dot(normal));
        Material m;
        const double depth = relief_depth_m(0, p.y(), p.x(), m);
        best = {t + depth / std::max(cos_incidence, 0.1), m, -1};
      }
    }
  }
  for (size_t i = 0; i < spheres.size(); ++i) {
    const Sphere& sp = spheres[i];
    if (t_s < sp.t_on_s || t_s >= sp.t_off_s) continue;
    double t;
    if (t_s >= sp.moved_at_s) {
      Sphere moved = sp;  // pushed (a target the boom hit)
      moved.centre_m += sp.moved_by_m;
      t = intersect_sphere(o, d, moved);
    } else {
      t = intersect_sphere(o, d, sp);
    }
    if (t < best.range_m) best = {t, sp.material, static_cast<int>(i)};
  }
  for (const auto& c : axial_cylinders) {
    const double t = intersect_axial_cylinder(o, d, c);
    if (t < best.range_m) best = {t, c.material, -1};
  }
  for (const auto& c : vertical_cylinders) {
    if (t_s < c.t_on_s || t_s >= c.t_off_s) continue;
    const double t = intersect_vertical_cylinder(o, d, c);
    if (t < best.range_m) best = {t, c.material, -1};
  }
  return best;
}

MachineBody MachineBody::ebz200s() {
  MachineBody b;
  // Main frame with the crawlers: its bottom is the floor (0.9 m below the body origin).
  b.boxes.push_back({{-1.4, -5.2, -0.9}, {1.4, 3.8, 0.3}, Material::kMachine});
  // Operator deck and roof plate under the three units.
  b.boxes.push_back({{-1.25, -3.9, 0.3}, {1.25, -1.6, 0.85}, Material::kMachine});
  // Cutting boom and head in front.
  b.boxes.push_back({{-0.6, 3.8, -0.6}, {0.6, 5.2, 0.8}, Material::kMachine});
  // Rear conveyor tail, raised at the back.
  b.boxes.push_back({{-0.45, -5.2, 0.3}, {0.45, -4.2, 0.6}, Material::kMachine});
  b.update_bounds();
  return b;
}

void MachineBody::update_bounds() {
  bounds = {};
  if (boxes.empty()) return;
  bounds.min_m = boxes.front().min_m;
  bounds.max_m = boxes.front().max_m;
  for (const auto& b : boxes) {
    bounds.min_m = bounds.min_m.cwiseMin(b.min_m);
    bounds.max_m = bounds.max_m.cwiseMax(b.max_m);
  }
}

double MachineBody::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
  // Most rays of a roof-mounted unit point away from the body: one test of the enclosing box.
  if (boxes.empty() || intersect_box(o, d, bounds) == kNever) return kNever;
  double best = kNever;
  for (const auto& box : boxes) best = std::min(best, intersect_box(o, d, box));
  return best;
}

}  // namespace rhpos::sim
