// rhpos calibrate: each unit's mounting (and the INS's) from a commissioning run and its survey
// (docs/commissioning.md).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "config/loader.hpp"
#include "config/rig_fragment.hpp"
#include "tools/calibrate/calibration_report.hpp"
#include "tools/calibrate/commissioning_run.hpp"
#include "tools/calibrate/rig_adjustment.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

cli::Spec spec() {
  cli::Spec s;
  s.summary = "each unit's mounting and the INS's from a commissioning run: a YAML fragment with 1-sigma, residuals";
  s.description =
      "Reads a recorded run of the machine standing at surveyed stations (rhpos record, or rhpos simulate "
      "commissioning) and the surveyor's STATIONS.csv (t_start,t_end,x,y,z[,yaw_deg,pitch_deg]: the reference "
      "point in the tunnel frame, and where surveyed the body's heading and pitch). Each unit's own known-radius "
      "sphere centres, found by rhposd's extraction and averaged per station, are adjusted against the survey and "
      "the INS attitude by least squares: every unit's position and angles, and the INS's heading and pitch "
      "mounting when the survey gives them, each with its 1-sigma. A station beyond chance is left out. Prints the "
      "report and the lidar.units[] / ins.rotation_deg keys to paste into rhposd.yaml, warns of any parameter the "
      "stations do not determine (and names the station that would), and draws the residuals. A run folder with a "
      "rig-truth.yaml (simulated) is compared with it.";
  s.positionals = {{"RUN_DIR", "the commissioning run folder"}};
  s.options = {
      {.name = "stations", .arg = "STATIONS.csv", .help = "the survey of the stations", .required = true},
      {.name = "out", .arg = "FILE", .help = "write the YAML fragment (lidar.units[], ins.rotation_deg) here",
       .default_text = "printed only"},
      {.name = "config-out", .arg = "FILE",
       .help = "write the run's whole configuration with the calibrated mountings here (ready for rhposd)"},
      {.name = "plot", .arg = "FILE", .help = "the residual plot, .png or .svg",
       .default_text = "FILE of --out with -residuals.png, else calibration-residuals.png"},
      {.name = "survey-std-mm", .arg = "MM", .help = "total-station noise of each reference point, mm",
       .default_value = "1"},
      {.name = "survey-angle-std-deg", .arg = "DEG", .help = "noise of each surveyed heading and pitch, degree",
       .default_value = "0.005"},
      {.name = "ins-attitude-std-deg", .arg = "DEG",
       .help = "the INS attitude's error at a station beyond its white noise, degree", .default_value = "0.005"},
      {.name = "centre-floor-mm", .arg = "MM",
       .help = "added to each unit's centre of a target per station and axis: the sphere's form, the range "
               "calibration, mm",
       .default_value = "0.5"},
      tool::quiet_option()};
  s.examples = {"rhpos simulate commissioning --out COM --seed 1",
                "rhpos calibrate COM --stations COM/STATIONS.csv --out rig.yaml"};
  return s;
}

bool positive(const cli::Parsed& args, const char* name, double& v) {
  const std::string t = args.get(name);
  char* end = nullptr;
  v = std::strtod(t.c_str(), &end);
  if (t.empty() || end != t.c_str() + t.size() || !(v > 0) || !std::isfinite(v)) {
    std::fprintf(stderr, "rhpos calibrate: --%s: found '%s', expected a positive number\n", name, t.c_str());
    return false;
  }
  return true;
}

bool write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) {
    std::fprintf(stderr, "rhpos calibrate: cannot write %s\n", path.c_str());
    return false;
  }
  return true;
}

int run(const cli::Parsed& args) {
  calib::GatherOptions g;
  g.run_dir = args.positional[0];
  g.stations_csv = args.get("stations");
  double survey_mm = 0, angle_deg = 0, ins_deg = 0, floor_mm = 0;
  if (!positive(args, "survey-std-mm", survey_mm) || !positive(args, "survey-angle-std-deg", angle_deg) ||
      !positive(args, "ins-attitude-std-deg", ins_deg) || !positive(args, "centre-floor-mm", floor_mm))
    return tool::kExitUsage;
  cli::Progress progress("calibrate", 0, "s of the stations", args.has("quiet"));
  g.on_progress = [&](double done_s, double total_s) {
    progress.set_total(total_s);
    progress.update(done_s);
  };
  calib::AdjustmentInput input;
  calib::GatherSummary summary;
  std::string error;
  const bool ok = calib::gather_observations(g, input, summary, error);
  progress.finish();
  if (!ok) {
    std::fprintf(stderr, "rhpos calibrate: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  input.noise.survey_position_std_m = survey_mm * 1e-3;
  input.noise.survey_angle_std_deg = angle_deg;
  input.noise.ins_attitude_std_deg = ins_deg;
  input.noise.centre_floor_m = floor_mm * 1e-3;
  const calib::AdjustmentResult result = calib::adjust_rig(input);
  if (!result.ok) {
    std::fprintf(stderr, "rhpos calibrate: %s\n", result.error.c_str());
    return tool::kExitUserError;
  }
  std::printf("calibrate %s with %s\n", g.run_dir.c_str(), g.stations_csv.c_str());
  std::printf("  revolutions in the stations / unit fixes:");
  for (size_t u = 0; u < input.unit_names.size(); ++u)
    std::printf(" %s %llu/%llu", input.unit_names[u].c_str(), static_cast<unsigned long long>(summary.revolutions[u]),
                static_cast<unsigned long long>(summary.fixes[u]));
  std::printf("\n");
  std::optional<calib::TruthComparison> truth;
  const std::string truth_path = (std::filesystem::path(g.run_dir) / "rig-truth.yaml").string();
  if (std::filesystem::exists(truth_path)) {
    config::RigFragment t;
    if (config::load_rig_fragment(truth_path, t, error))
      truth = calib::compare_with_truth(input, result, t);
    else
      std::fprintf(stderr, "rhpos calibrate: note: %s (not compared)\n", error.c_str());
  }
  std::printf("%s\n", calib::format_report(input, result, truth).c_str());
  const std::string header = "rhpos calibrate " + g.run_dir + " --stations " + g.stations_csv +
                             "\nPaste into rhposd.yaml: each unit's position_m and rotation_deg under its name, and "
                             "ins.rotation_deg.";
  const std::string fragment = config::format_rig_fragment(calib::result_fragment(input, result), header);
  std::printf("%s", fragment.c_str());
  const std::string out = args.get("out");
  std::string plot_path = args.get("plot");
  if (plot_path.empty())
    plot_path = out.empty() ? "calibration-residuals.png"
                            : (std::filesystem::path(out).replace_extension("").string() + "-residuals.png");
  if (!out.empty()) {
    if (!write_file(out, fragment)) return tool::kExitUserError;
    cli::print_wrote(out);
  }
  if (args.has("config-out")) {
    config::Config cfg = summary.config;
    if (!config::apply_rig_fragment(calib::result_fragment(input, result), cfg, error)) {
      std::fprintf(stderr, "rhpos calibrate: %s\n", error.c_str());
      return tool::kExitUserError;
    }
    if (!write_file(args.get("config-out"), config::dump_config(cfg))) return tool::kExitUserError;
    cli::print_wrote(args.get("config-out"));
  }
  if (!calib::save_residual_plot(input, result, plot_path, error)) {
    std::fprintf(stderr, "rhpos calibrate: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  cli::print_wrote(plot_path);
  return tool::kExitOk;
}

const tool::Registration reg("calibrate", spec(), &run);

}  // namespace
