// rhpos evaluate scores what rhpos replay wrote: a short simulated s-curve is replayed once, and
// copies of the replay folder edited by hand (one fix moved, one valid pose moved by 20 cm, one
// frame's result changed) change exactly the figures they should.

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/simulated_run.hpp"
#include "tools/replay/replay_files.hpp"
#include "fusion/guidance/guide.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> read_lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

void write_lines(const fs::path& p, const std::vector<std::string>& lines) {
  std::ofstream out(p);
  for (const auto& l : lines) out << l << "\n";
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
  return f;
}

std::string join(const std::vector<std::string>& f) {
  std::string o;
  for (size_t i = 0; i < f.size(); ++i) o += (i ? "," : "") + f[i];
  return o;
}

size_t column(const std::string& header, const std::string& name) {
  const auto f = fields(header);
  for (size_t i = 0; i < f.size(); ++i)
    if (f[i] == name) return i;
  ADD_FAILURE() << "no column " << name << " in " << header;
  return 0;
}

// The header rhpos replay writes for guidance.csv (its documented table) is the one the row
// formatter follows.
TEST(GuidanceCsv, TheDocumentedHeaderIsTheFormattersOwn) {
  EXPECT_EQ(replay::csv_header(replay::replay_file("guidance.csv")), fusion::guidance::kGuidanceCsvHeader);
}

class Evaluation : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir() = fs::temp_directory_path() / ("rhpos_evaluation_" + std::to_string(::getpid()));
    fs::remove_all(dir());
    std::string error;
    ASSERT_TRUE(test::simulate_on_paper_rig("s-curve", {"duration_s=4"}, 3, run().string(), error)) << error;
    replay::ReplayOptions ro;
    ro.run_dir = run().string();
    ro.out_dir = rep().string();
    replay::ReplaySummary rs;
    ASSERT_TRUE(replay::run_replay(ro, rs, error)) << error;
    ASSERT_TRUE(replay::evaluate_replay(run().string(), rep().string(), {}, base(), error)) << error;
  }
  static void TearDownTestSuite() { fs::remove_all(dir()); }
  static fs::path& dir() {
    static fs::path d;
    return d;
  }
  static fs::path run() { return dir() / "run"; }
  static fs::path rep() { return dir() / "replay"; }
  static replay::Evaluation& base() {
    static replay::Evaluation e;
    return e;
  }
  /// A copy of the replay folder to edit.
  static fs::path copy_of_replay(const std::string& name) {
    const fs::path d = dir() / name;
    fs::remove_all(d);
    fs::copy(rep(), d, fs::copy_options::recursive);
    return d;
  }
  static replay::Evaluation evaluate(const fs::path& replay_dir) {
    replay::Evaluation e;
    std::string error;
    EXPECT_TRUE(replay::evaluate_replay(run().string(), replay_dir.string(), {}, e, error)) << error;
    return e;
  }
};

TEST_F(Evaluation, FiguresComeFromTheReplaysFiles) {
  const replay::Evaluation& e = base();
  // Every frame of frames.csv and every fix of fixes.csv is counted, nothing else.
  EXPECT_EQ(static_cast<size_t>(e.fixes.frames), read_lines(rep() / "frames.csv").size() - 1);
  EXPECT_EQ(static_cast<size_t>(e.fixes.fixes), read_lines(rep() / "fixes.csv").size() - 1);
  ASSERT_GT(e.fixes.fixes, 20);
  EXPECT_EQ(e.fixes.mode, "refined");
  EXPECT_GT(e.fixes.eligible_frames, 20);
  EXPECT_GE(e.fixes.detection_rate, 0.9);
  EXPECT_EQ(e.fixes.false_fixes, 0);
  EXPECT_LT(e.fixes.median_cm, 1.5);
  EXPECT_GT(e.fixes.crlb_ratio_median, 0.0);
  EXPECT_LT(e.fixes.crlb_ratio_median, 1.5);
  // The stated uncertainties are of the right size: error / std near 1, not 0.01 nor 100.
  for (double r : {e.fixes.error_over_std.x, e.fixes.error_over_std.y, e.fixes.error_over_std.z}) {
    EXPECT_GT(r, 0.05);
    EXPECT_LT(r, 3.0);
  }
  EXPECT_EQ(e.fixes.good_fixes_refused, 0.0);
  EXPECT_GT(e.fixes.good_fixes, 20);
  EXPECT_GT(e.valid_pose.poses, 200u);
  EXPECT_LT(e.valid_pose.max_error_m, 0.03);
  EXPECT_LT(e.valid_pose.over_3sigma_fraction, 0.05);
  // 4 s of run: the first half second after the first fix is initialising (fusion.valid_after_first_fix_s).
  EXPECT_GT(e.valid_pose.availability, 0.8);
  EXPECT_GT(e.valid_pose.availability_poses, 200u);
  ASSERT_FALSE(e.fixes.by_rings.empty());
  ASSERT_FALSE(e.fixes.by_distance.empty());
  const std::string json = replay::evaluation_json(e);
  for (const char* key :
       {"\"mean_hausdorff_cm\"", "\"ate_rmse_cm\"", "\"max_error_cm\"", "\"output_rate_hz\"", "\"fixes_rejected\"",
        "\"perception\"", "\"refined\"", "\"fix_error_cm\"", "\"by_distance\"", "\"by_rings\"", "\"crlb_ratio_median\"",
        "\"detection_rate\"", "\"false_fixes\"", "\"fix_error_over_std_rms\"", "\"good_fixes_refused\"",
        "\"valid_pose\"", "\"over_3sigma_fraction\"", "\"error_over_std_rms\"", "\"availability\"",
        "\"fused_over_lidar_xyz\""})
    EXPECT_NE(json.find(key), std::string::npos) << key;
}

TEST_F(Evaluation, Fig5PlotsTheFusedErrorAgainstTimeInsideItsStatedBand) {
  const replay::TrajectoryEvaluation& t = base().trajectory;
  // The std of every fused pose is read from poses.csv with it.
  ASSERT_EQ(t.fused_std_m.size(), t.fused_path.size());
  ASSERT_GT(t.fused_std_m.size(), 200u);
  for (const auto& s : t.fused_std_m) {
    ASSERT_GT(s.minCoeff(), 0.0);
    ASSERT_LT(s.maxCoeff(), 1.0);
  }
  const fs::path d = dir() / "fig5";
  fs::create_directories(d);
  std::string error;
  ASSERT_TRUE(replay::write_fig5_plot(t, (d / "fig5.svg").string(), error)) << error;
  ASSERT_TRUE(replay::write_fig5_plot(t, (d / "fig5.png").string(), error)) << error;
  EXPECT_GT(fs::file_size(d / "fig5.png"), 10000u);
  EXPECT_GT(fs::file_size(d / "fig5.svg"), 10000u);
  // What was drawn: two path views, then the error on each axis inside its band.
  const std::vector<plot::Figure> panels = replay::fig5_panels(t);
  ASSERT_EQ(panels.size(), 5u);
  EXPECT_EQ(panels[0].title, "Y-X plane");
  EXPECT_EQ(panels[1].title, "Y-Z plane");
  for (const plot::Figure& f : {panels[0], panels[1]}) {
    ASSERT_EQ(f.series.size(), 3u);
    EXPECT_EQ(f.series[0].label, "true path");
    EXPECT_EQ(f.series[1].label, "LiDAR");
    EXPECT_EQ(f.series[2].label, "fused");
    EXPECT_EQ(f.series[2].x.size(), t.fused_path.size());
  }
  const char* axis[3] = {"X", "Y", "Z"};
  for (int a = 0; a < 3; ++a) {
    const plot::Figure& f = panels[2 + a];
    EXPECT_EQ(f.title, std::string("Fused error in ") + axis[a] + " against time");
    EXPECT_EQ(f.y_label, std::string(axis[a]) + " error (cm)");
    EXPECT_EQ(f.x_label, "time since the run's start (s)");
    // One band per axis over the run: the poses' stated std went in, +-3 of it around zero.
    ASSERT_EQ(f.bands.size(), 1u);
    EXPECT_EQ(f.bands[0].label, "±3σ (stated std)");
    ASSERT_GT(f.bands[0].x.size(), 200u);
    for (size_t i = 0; i < f.bands[0].hi.size(); ++i) {
      ASSERT_GT(f.bands[0].hi[i], 0.0);
      ASSERT_DOUBLE_EQ(f.bands[0].lo[i], -f.bands[0].hi[i]);
    }
    ASSERT_EQ(f.series.size(), 1u);
    EXPECT_EQ(f.series[0].label, "fused − true");
    EXPECT_EQ(f.series[0].x.size(), f.bands[0].x.size());
  }
  // A poses.csv without the std columns cannot give the band: a clear error, not a plot of zeros.
  const fs::path bare = copy_of_replay("no_std");
  auto lines = read_lines(bare / "poses.csv");
  const size_t sx = column(lines[0], "std_x");
  for (auto& l : lines) {
    auto f = fields(l);
    f.erase(f.begin() + static_cast<long>(sx));
    l = join(f);
  }
  write_lines(bare / "poses.csv", lines);
  replay::TrajectoryEvaluation e;
  EXPECT_FALSE(replay::evaluate_trajectories(run().string(), bare.string(), e, error));
  EXPECT_NE(error.find("std_x"), std::string::npos) << error;
}

TEST_F(Evaluation, AFixMovedByHandInFixesCsvIsScored) {
  const fs::path d = copy_of_replay("moved_fix");
  auto lines = read_lines(d / "fixes.csv");
  ASSERT_GT(lines.size(), 10u);
  const size_t cx = column(lines[0], "c_x"), x = column(lines[0], "x"), sx = column(lines[0], "std_x");
  auto f = fields(lines[5]);
  // The centre half a metre off in B (a false fix), the reference point 20 std off in x.
  f[cx] = std::to_string(std::stod(f[cx]) + 0.5);
  const double std_x = std::stod(f[sx]);
  f[x] = std::to_string(std::stod(f[x]) + 20 * std_x);
  lines[5] = join(f);
  write_lines(d / "fixes.csv", lines);
  const replay::Evaluation e = evaluate(d);
  EXPECT_EQ(e.fixes.fixes, base().fixes.fixes);
  EXPECT_EQ(e.fixes.fixes_off_target, base().fixes.fixes_off_target + 1);
  EXPECT_EQ(e.fixes.false_fixes, base().fixes.false_fixes + 1);
  EXPECT_EQ(e.fixes.detected, base().fixes.detected - 1);
  // One fix 20 std off among n: the RMS of x grows to at least sqrt(400 / n).
  const double n = static_cast<double>(e.fixes.error_over_std.samples);
  EXPECT_GE(e.fixes.error_over_std.x, std::sqrt(19.0 * 19.0 / n));
  EXPECT_GT(e.fixes.error_over_std.x, base().fixes.error_over_std.x + 0.5);
  EXPECT_DOUBLE_EQ(e.fixes.error_over_std.y, base().fixes.error_over_std.y);
  EXPECT_EQ(e.fixes.good_fixes, base().fixes.good_fixes - 1);
}

/// Moves the first valid pose of the second half of `file` 20 cm along x.
void move_a_valid_pose(const fs::path& file) {
  auto lines = read_lines(file);
  const size_t x = column(lines[0], "x"), status = column(lines[0], "status");
  size_t row = 0;
  for (size_t i = lines.size() / 2; i < lines.size() && !row; ++i)
    if (std::stoul(fields(lines[i])[status]) & 1u) row = i;
  ASSERT_NE(row, 0u) << "no valid pose in the second half of " << file;
  auto f = fields(lines[row]);
  f[x] = std::to_string(std::stod(f[x]) + 0.20);
  lines[row] = join(f);
  write_lines(file, lines);
}

TEST_F(Evaluation, AValidPoseIsScoredAsTheOutputsCarriedIt) {
  // What the controller acts on: outputs.csv. A pose moved in poses.csv alone changes nothing.
  EXPECT_EQ(base().valid_pose.scored_on, "outputs.csv");
  const fs::path d = copy_of_replay("moved_internal_pose");
  move_a_valid_pose(d / "poses.csv");
  const replay::Evaluation e = evaluate(d);
  EXPECT_DOUBLE_EQ(e.valid_pose.max_error_m, base().valid_pose.max_error_m);
  // A replay from before outputs.csv: the localizer's poses, and then the moved one shows.
  fs::remove(d / "outputs.csv");
  const replay::Evaluation old = evaluate(d);
  EXPECT_EQ(old.valid_pose.scored_on, "poses.csv");
  EXPECT_GT(old.valid_pose.max_error_m * 100, 19.0);
}

TEST_F(Evaluation, A20CmErrorInAValidPoseShows) {
  const fs::path d = copy_of_replay("moved_pose");
  move_a_valid_pose(d / "outputs.csv");
  const replay::Evaluation e = evaluate(d);
  ASSERT_EQ(e.valid_pose.poses, base().valid_pose.poses);
  EXPECT_GT(e.valid_pose.max_error_m * 100, 19.0);
  EXPECT_LT(e.valid_pose.max_error_m * 100, 21.5);
  const double one = 1.0 / static_cast<double>(e.valid_pose.poses);
  EXPECT_NEAR(e.valid_pose.over_3sigma_fraction, base().valid_pose.over_3sigma_fraction + one, 1e-9);
  EXPECT_GT(e.valid_pose.error_over_std.x, base().valid_pose.error_over_std.x);
  EXPECT_DOUBLE_EQ(e.valid_pose.error_over_std.z, base().valid_pose.error_over_std.z);
}

TEST_F(Evaluation, FramesCsvDecidesDetectionAndAvailability) {
  const fs::path d = copy_of_replay("no_frames_found");
  auto lines = read_lines(d / "frames.csv");
  for (size_t i = 1; i < lines.size(); ++i) {
    auto f = fields(lines[i]);
    if (f[1] == "fix") f[1] = "no_cluster";
    lines[i] = join(f);
  }
  write_lines(d / "frames.csv", lines);
  const replay::Evaluation e = evaluate(d);
  EXPECT_EQ(e.fixes.detected, 0);
  EXPECT_EQ(e.fixes.detection_rate, 0.0);
  EXPECT_EQ(e.fixes.frame_results.count("fix"), 0u);
  EXPECT_GT(e.fixes.frame_results.at("no_cluster"), 20);
  // The fixes themselves are still scored.
  EXPECT_EQ(e.fixes.fixes_scored, base().fixes.fixes_scored);
}

TEST_F(Evaluation, AReplayWithoutFramesCsvIsAUserError) {
  const fs::path d = copy_of_replay("old_replay");
  fs::remove(d / "frames.csv");
  replay::Evaluation e;
  std::string error;
  EXPECT_FALSE(replay::evaluate_replay(run().string(), d.string(), {}, e, error));
  EXPECT_NE(error.find("frames.csv"), std::string::npos) << error;
}

TEST_F(Evaluation, TheControllersCommandsInTheRunAreReplayed) {
  // commands.csv beside ins.log (docs/formats.md): the controller selects target 1 after 1 s and
  // re-initialises the filter after 2 s; replay applies them where rhposd's ESKF thread would.
  const fs::path r = dir() / "commands-run";
  fs::remove_all(r);
  fs::copy(run(), r, fs::copy_options::recursive);
  std::ifstream ins(r / "ins.log");
  std::string first;
  std::getline(ins, first);
  const double t0 = std::stod(first.substr(0, first.find(' ')));
  {
    std::ofstream c(r / "commands.csv");
    c << "t,command,value\n" << std::fixed << t0 + 1.0 << ",select_target,1\n" << t0 + 2.0 << ",reinitialise,1\n"
      << t0 + 2.5 << ",select_target,9\n";
  }
  replay::ReplayOptions ro;
  ro.run_dir = r.string();
  ro.out_dir = (dir() / "commands-replay").string();
  replay::ReplaySummary rs;
  std::string error;
  ASSERT_TRUE(replay::run_replay(ro, rs, error)) << error;
  EXPECT_EQ(rs.commands, 2u);
  EXPECT_EQ(rs.commands_refused, 1u);  // 9 is not surveyed
  EXPECT_EQ(rs.counters.reinitialisations, 1u);
  // Initialising again right after the restart, valid before it and again later.
  std::ifstream poses(dir() / "commands-replay" / "poses.csv");
  std::string line;
  std::getline(poses, line);
  const size_t status = column(line, "status");
  bool valid_before = false, initialising_after = false, valid_after = false;
  while (std::getline(poses, line)) {
    const auto f = fields(line);
    const double t = std::stod(f[0]) - t0;
    const unsigned st = static_cast<unsigned>(std::stoul(f[status]));
    if (t < 2.0 && (st & fusion::kStatusFusedValid)) valid_before = true;
    if (t > 2.0 && t < 2.1 && (st & fusion::kStatusInitialising)) initialising_after = true;
    if (t > 3.0 && (st & fusion::kStatusFusedValid)) valid_after = true;
  }
  EXPECT_TRUE(valid_before);
  EXPECT_TRUE(initialising_after);
  EXPECT_TRUE(valid_after);

  // A row the controller could not have written is refused with its line.
  {
    std::ofstream c(r / "commands.csv", std::ios::trunc);
    c << "t,command,value\n" << std::fixed << t0 + 1.0 << ",reinitialise,2\n";
  }
  EXPECT_FALSE(replay::run_replay(ro, rs, error));
  EXPECT_NE(error.find("commands.csv:2: "), std::string::npos) << error;
  EXPECT_NE(error.find("expected"), std::string::npos) << error;
}

TEST_F(Evaluation, OutputsCsvShowsWhatTheOutputsCarriedThroughAnInsSilence) {
  // The INS falls silent for 1 s of the run (its log lines cut out): outputs.csv, the daemon's
  // publication policy on the recorded receive times, carries the fix poses on the last INS sample
  // (not valid: they describe an old moment), keeps the heartbeat going with the last pose, degraded
  // and never valid once past ins.timeout_s, then the LiDAR-only poses of the fixes; and while the
  // INS talks it carries the fix poses (one per fix) besides the INS-rate poses.
  const fs::path r = dir() / "ins-silence-run";
  fs::remove_all(r);
  fs::copy(run(), r, fs::copy_options::recursive);
  std::vector<std::string> ins = read_lines(r / "ins.log");
  const double t0 = std::stod(ins.front().substr(0, ins.front().find(' ')));
  std::vector<std::string> kept;
  for (const auto& l : ins) {
    const double t = std::stod(l.substr(0, l.find(' '))) - t0;
    if (t < 2.0 || t >= 3.0) kept.push_back(l);
  }
  ASSERT_LT(kept.size(), ins.size());
  write_lines(r / "ins.log", kept);
  replay::ReplayOptions ro;
  ro.run_dir = r.string();
  ro.out_dir = (dir() / "ins-silence-replay").string();
  replay::ReplaySummary rs;
  std::string error;
  ASSERT_TRUE(replay::run_replay(ro, rs, error)) << error;
  const auto rig = config::load_config_file((r / "config.yaml").string());
  ASSERT_TRUE(rig.ok());
  const double timeout_s = rig.config.ins.timeout_s, max_age_s = rig.config.fusion.valid_max_pose_age_s;
  ASSERT_LT(max_age_s, timeout_s) << "the rig this test needs: fixes published during the silence";
  const std::vector<std::string> out = read_lines(fs::path(ro.out_dir) / "outputs.csv");
  ASSERT_GT(out.size(), 2u);
  const size_t t_out = column(out[0], "t_out"), seq = column(out[0], "sequence"), t_pose = column(out[0], "t"),
               status = column(out[0], "status");
  EXPECT_EQ(out.size() - 1, rs.outputs);
  uint64_t last_seq = 0;
  size_t stale = 0, aged = 0, valid_late = 0;
  double max_gap_s = 0, last_t_out = -1;
  for (size_t i = 1; i < out.size(); ++i) {
    const auto f = fields(out[i]);
    const uint64_t sq = std::stoull(f[seq]);
    EXPECT_EQ(sq, last_seq + 1) << "the sequence is the heartbeat: no gap, no repeat (row " << i << ")";
    last_seq = sq;
    const double to = std::stod(f[t_out]) - t0, age_s = std::stod(f[t_out]) - std::stod(f[t_pose]);
    const unsigned st = static_cast<unsigned>(std::stoul(f[status]));
    if (last_t_out >= 0 && to > 0.5) max_gap_s = std::max(max_gap_s, to - last_t_out);
    last_t_out = to;
    if (age_s > max_age_s + 1e-6 && (st & fusion::kStatusFusedValid)) ++valid_late;
    if (to > 2.0 && to < 3.0 && (st & fusion::kStatusDegraded) && !(st & fusion::kStatusLidarOnly)) {
      EXPECT_EQ(st & (fusion::kStatusFusedValid | fusion::kStatusInsOk), 0u) << out[i];
      if (st & fusion::kStatusLidarFixFresh)
        ++aged;  // a fix pose on the last INS sample
      else
        ++stale;
    }
  }
  EXPECT_EQ(valid_late, 0u) << "a pose older than fusion.valid_max_pose_age_s went out valid";
  EXPECT_GE(aged, 3u) << "fixes within the INS timeout go out, not valid";
  EXPECT_EQ(aged, rs.outputs_aged) << "the replay counts them";
  // Past the timeout and until the first LiDAR-only pose (the next fix), the last pose goes out
  // stale at the INS rate.
  EXPECT_GE(stale, 3u) << "the last pose republished as stale while the INS is silent";
  EXPECT_LE(max_gap_s, 1.0 / rig.config.ins.expected_rate_hz + timeout_s + 1e-6) << "the heartbeat stopped";
  // One fix pose per fix handed while the INS talked, on top of one output per new pose.
  EXPECT_GT(rs.outputs, rs.poses);
}

}  // namespace
}  // namespace rhpos
