#include "tools/calibrate/calibration_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "fusion/frames.hpp"
#include "tools/plot/plot.hpp"

namespace rhpos::calib {

namespace {

std::string fmt(const char* f, double a = 0, double b = 0, double c = 0, double d = 0, double e = 0,
                double g = 0) {
  char buf[512];
  std::snprintf(buf, sizeof buf, f, a, b, c, d, e, g);
  return buf;
}

std::array<double, 6> params_of(const config::Extrinsics& e) {
  return {e.position_m[0], e.position_m[1], e.position_m[2], e.rotation_deg.yaw, e.rotation_deg.pitch,
          e.rotation_deg.roll};
}

}  // namespace

config::RigFragment result_fragment(const AdjustmentInput& in, const AdjustmentResult& r) {
  config::RigFragment f;
  for (size_t u = 0; u < r.units.size(); ++u) f.units.push_back({in.unit_names[u], r.units[u].extrinsics, r.units[u].sigma});
  f.ins_rotation_deg = r.ins_rotation_deg;
  f.ins_sigma_deg = r.ins_sigma_deg;
  f.ins_comment = r.ins_yaw_pitch_estimated ? "roll held as configured" : "held as configured (no surveyed attitude)";
  return f;
}

TruthComparison compare_with_truth(const AdjustmentInput& in, const AdjustmentResult& r,
                                   const config::RigFragment& truth) {
  TruthComparison c;
  for (size_t u = 0; u < r.units.size(); ++u)
    for (const auto& t : truth.units) {
      if (t.name != in.unit_names[u]) continue;
      const auto est = params_of(r.units[u].extrinsics), tru = params_of(t.extrinsics);
      for (int i = 0; i < 6; ++i) {
        TruthComparison::Row row;
        row.parameter = in.unit_names[u] + "." + kUnitParameterNames[i];
        row.angle = i >= 3;
        row.error = row.angle ? fusion::wrap_deg(est[i] - tru[i]) : est[i] - tru[i];
        row.sigma = r.units[u].sigma[i];
        if (row.angle)
          c.worst_rotation_deg = std::max(c.worst_rotation_deg, std::abs(row.error));
        else
          c.worst_position_m = std::max(c.worst_position_m, std::abs(row.error));
        if (row.sigma > 0) c.worst_normalised = std::max(c.worst_normalised, std::abs(row.error) / row.sigma);
        c.rows.push_back(row);
      }
    }
  if (truth.ins_rotation_deg && r.ins_yaw_pitch_estimated) {
    const double est[2] = {r.ins_rotation_deg.yaw, r.ins_rotation_deg.pitch};
    const double tru[2] = {truth.ins_rotation_deg->yaw, truth.ins_rotation_deg->pitch};
    const char* names[2] = {"ins.rotation_deg.yaw", "ins.rotation_deg.pitch"};
    for (int i = 0; i < 2; ++i)
      c.rows.push_back({names[i], fusion::wrap_deg(est[i] - tru[i]), r.ins_sigma_deg[i], true});
  }
  return c;
}

std::string format_report(const AdjustmentInput& in, const AdjustmentResult& r,
                          const std::optional<TruthComparison>& truth) {
  std::string s;
  size_t used = 0;
  for (const auto& st : r.stations) used += st.used;
  s += fmt("stations: %.0f, used %.0f; chi-square %.1f over %.0f degrees of freedom (%.2f each); %.0f iterations\n",
           static_cast<double>(r.stations.size()), static_cast<double>(used), r.chi2, r.dof,
           r.dof > 0 ? r.chi2 / r.dof : 0.0, r.iterations);
  s += "\nunits (estimate, change from the configuration, 1-sigma):\n";
  for (size_t u = 0; u < r.units.size(); ++u) {
    const auto est = params_of(r.units[u].extrinsics), nom = params_of(in.nominal_units[u]);
    s += "  " + in.unit_names[u] + fmt(" (seen at %.0f stations)\n", r.units[u].stations_seen);
    for (int i = 0; i < 6; ++i) {
      const bool angle = i >= 3;
      const double change = angle ? fusion::wrap_deg(est[i] - nom[i]) : est[i] - nom[i];
      s += "    " + std::string(kUnitParameterNames[i]) + std::string(20 - std::string(kUnitParameterNames[i]).size(), ' ');
      s += angle ? fmt("%10.4f deg  change %+8.4f deg  1-sigma %.4f deg\n", est[i], change, r.units[u].sigma[i])
                 : fmt("%10.4f m    change %+7.1f mm   1-sigma %.2f mm\n", est[i], change * 1e3, r.units[u].sigma[i] * 1e3);
    }
  }
  s += fmt("  ins.rotation_deg  yaw %.4f  pitch %.4f  roll %.4f deg", r.ins_rotation_deg.yaw, r.ins_rotation_deg.pitch,
           r.ins_rotation_deg.roll);
  s += r.ins_yaw_pitch_estimated
           ? fmt("  (1-sigma %.4f, %.4f deg; roll held)\n", r.ins_sigma_deg[0], r.ins_sigma_deg[1])
           : std::string("  (held as configured)\n");
  if (!r.relative.empty()) {
    s += "\nunits relative to " + in.unit_names[0] + " (its frame; 1-sigma):\n";
    for (const auto& p : r.relative)
      s += "  " + in.unit_names[static_cast<size_t>(p.to)] +
           fmt(": position [%.4f, %.4f, %.4f] m (%.1f, %.1f, %.1f mm)", p.position_m.x(), p.position_m.y(),
               p.position_m.z(), p.sigma[0] * 1e3, p.sigma[1] * 1e3, p.sigma[2] * 1e3) +
           fmt(", yaw %.4f pitch %.4f roll %.4f deg (%.4f, %.4f, ", p.rotation_deg.yaw, p.rotation_deg.pitch,
               p.rotation_deg.roll, p.sigma[3], p.sigma[4]) +
           fmt("%.4f deg)\n", p.sigma[5]);
  }
  s += "\nresiduals per station (survey: surveyed minus adjusted reference point, mm; units: centre residual mm, "
       "and over its 1-sigma):\n";
  s += "  station  line  target  used  survey dx dy dz        ";
  for (const auto& n : in.unit_names) s += n + std::string(n.size() < 16 ? 16 - n.size() : 1, ' ');
  s += "\n";
  for (size_t k = 0; k < r.stations.size(); ++k) {
    const StationResidual& st = r.stations[k];
    const auto& targets = in.stations[k].targets;
    for (size_t t = 0; t < std::max<size_t>(1, targets.size()); ++t) {
      s += fmt("  %7.0f  %4.0f  ", static_cast<double>(k + 1), in.stations[k].line) +
           (targets.empty() ? std::string("    --  ") : fmt("%6.0f  ", targets[t].target_id)) +
           (st.used ? "yes   " : "no    ") +
           fmt("%+5.1f %+5.1f %+5.1f    ", st.survey_residual_m.x() * 1e3, st.survey_residual_m.y() * 1e3,
               st.survey_residual_m.z() * 1e3);
      for (size_t u = 0; u < in.unit_names.size(); ++u) {
        if (t < st.residual_L_m.size() && st.residual_L_m[t][u])
          s += fmt("%5.2f mm %4.1fs   ", st.residual_L_m[t][u]->norm() * 1e3, st.normalised[t][u]);
        else
          s += "--              ";
      }
      s += "\n";
    }
    if (!st.note.empty()) s += "           " + st.note + "\n";
    for (size_t t = 0; t < st.sighting_notes.size(); ++t)
      for (size_t u = 0; u < st.sighting_notes[t].size(); ++u)
        if (!st.sighting_notes[t][u].empty())
          s += "           target " + std::to_string(targets[t].target_id) + ", " + in.unit_names[u] + ": " +
               st.sighting_notes[t][u] + "\n";
  }
  s += "\neach unit's centre per station and target (frames, lines on the target, 1-sigma per axis in L, mm):\n";
  for (size_t k = 0; k < in.stations.size(); ++k)
    for (const auto& ts : in.stations[k].targets) {
      s += fmt("  %7.0f  target %.0f", static_cast<double>(k + 1), ts.target_id);
      for (size_t u = 0; u < in.unit_names.size(); ++u) {
        const UnitSighting& g = ts.units[u];
        if (!g.seen) {
          s += "   " + in.unit_names[u] + " --";
          continue;
        }
        const Eigen::Vector3d sd = g.cov_L_m2.diagonal().cwiseSqrt() * 1e3;
        s += "   " + in.unit_names[u] +
             fmt(" %.0f fr %.1f lines %.2f/%.2f/%.2f", g.frames, g.rings, sd.x(), sd.y(), sd.z());
      }
      s += "\n";
    }
  if (truth) {
    s += "\nagainst the run's rig-truth.yaml (error, error over 1-sigma):\n";
    for (const auto& row : truth->rows)
      s += "  " + row.parameter + std::string(row.parameter.size() < 28 ? 28 - row.parameter.size() : 1, ' ') +
           (row.angle ? fmt("%+8.4f deg  %5.2f\n", row.error, row.sigma > 0 ? std::abs(row.error) / row.sigma : 0.0)
                      : fmt("%+8.2f mm   %5.2f\n", row.error * 1e3, row.sigma > 0 ? std::abs(row.error) / row.sigma : 0.0));
    s += fmt("  worst: position %.2f mm, rotation %.4f deg, error over 1-sigma %.2f\n", truth->worst_position_m * 1e3,
             truth->worst_rotation_deg, truth->worst_normalised);
  }
  if (!r.warnings.empty()) {
    s += "\nwarnings:\n";
    for (const auto& w : r.warnings) s += "  - " + w + "\n";
  }
  for (const auto& g : r.suggestions) {
    const bool angle = g.parameter.find("rotation") != std::string::npos;
    s += "  - an extra station with the reference point at x " + fmt("%.1f m, y %.1f m (%.1f m from the target), ", g.x_m, g.y_m, g.distance_m) +
         fmt("heading %+.0f deg, pitch %+.0f deg would bring ", g.heading_deg, g.pitch_deg) + g.parameter +
         (angle ? fmt(" from %.4f to %.4f deg (1-sigma)\n", g.sigma_now, g.sigma_with)
                : fmt(" from %.2f to %.2f mm (1-sigma)\n", g.sigma_now * 1e3, g.sigma_with * 1e3));
  }
  return s;
}

bool save_residual_plot(const AdjustmentInput& in, const AdjustmentResult& r, const std::string& path,
                        std::string& error) {
  plot::Figure mm, norm;
  mm.title = "Centre residual per station";
  mm.x_label = "station";
  mm.y_label = "|measured - adjusted| (mm)";
  norm.title = "Centre residual over its 1-sigma";
  norm.x_label = "station";
  norm.y_label = "residual / sigma";
  for (size_t u = 0; u < in.unit_names.size(); ++u) {
    std::vector<double> x, y_mm, y_n, xo, yo;
    for (size_t k = 0; k < r.stations.size(); ++k) {
      const auto& st = r.stations[k];
      for (size_t t = 0; t < st.residual_L_m.size(); ++t) {
        if (!st.residual_L_m[t][u]) continue;
        const double off = 0.08 * (static_cast<double>(u) - 0.5 * static_cast<double>(in.unit_names.size() - 1));
        x.push_back(static_cast<double>(k + 1) + off);
        y_mm.push_back(st.residual_L_m[t][u]->norm() * 1e3);
        y_n.push_back(st.normalised[t][u]);
        if (!st.used) {
          xo.push_back(x.back());
          yo.push_back(y_mm.back());
        }
      }
    }
    auto& a = mm.add_scatter(in.unit_names[u], x, y_mm);
    a.marker_radius_px = 4;
    auto& b = norm.add_scatter(in.unit_names[u], x, y_n);
    b.marker_radius_px = 4;
    b.color = a.color = plot::palette(u);
    if (!xo.empty()) {
      auto& c = mm.add_scatter(u == 0 ? "left out" : "", xo, yo);
      c.marker_radius_px = 8;
      c.color = plot::Color{200, 0, 0};
      c.style = plot::Style::kScatter;
    }
  }
  const double n = static_cast<double>(r.stations.size());
  norm.add_line("3 sigma", {0.5, n + 0.5}, {3, 3}).dashed = true;
  mm.x_range = norm.x_range = std::pair{0.5, n + 0.5};
  norm.y_range = std::pair{0.0, 4.0};
  return plot::save_grid({mm, norm}, 1, path, error);
}

}  // namespace rhpos::calib
