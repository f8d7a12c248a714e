// INS plausibility through `rhpos replay` (the daemon's fusion code) on simulated runs: a whole
// s-curve and a random world refuse no sample; absurd $GPFPD sentences injected into the s-curve's
// ins.log are refused and counted, and the fused pose does not move by more than its std while
// valid; a persistent step of the INS is not valid until the fixes confirm it, then valid again
// where the machine is.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "config/loader.hpp"
#include "drivers/ins/gpfpd.hpp"
#include "drivers/ins/sentence.hpp"
#include "fusion/pose.hpp"
#include "tests/support/simulated_run.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

fs::path work_dir() {
  static const fs::path dir = fs::temp_directory_path() / ("rhpos_ins_plausibility_" + std::to_string(::getpid()));
  return dir;
}

config::Config rig() {
  config::Config c;
  std::string error;
  EXPECT_TRUE(test::paper_rig(c, error)) << error;
  return c;
}

struct Pose {
  double x, y, z, std_max;
  uint32_t status;
};

/// poses.csv by time (the text of t: the same INS sample in two replays has the same one).
std::map<std::string, Pose> read_poses(const fs::path& file) {
  std::map<std::string, Pose> out;
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<std::string> c;
    while (std::getline(ss, cell, ',')) c.push_back(cell);
    if (c.size() < 11) continue;
    Pose p{std::stod(c[1]), std::stod(c[2]), std::stod(c[3]),
           std::max({std::stod(c[7]), std::stod(c[8]), std::stod(c[9])}), static_cast<uint32_t>(std::stoul(c[10]))};
    out[c[0]] = p;
  }
  return out;
}

/// The pose of `poses` within 0.1 ms of the time `key` (two replays of runs that differ in a few
/// sentences map the device time onto the host clock a fraction of a microsecond apart).
std::map<std::string, Pose>::const_iterator nearest(const std::map<std::string, Pose>& poses, const std::string& key) {
  const double t = std::stod(key);
  auto it = poses.lower_bound(key);
  for (auto c : {it, it == poses.begin() ? it : std::prev(it)})
    if (c != poses.end() && std::abs(std::stod(c->first) - t) < 1e-4) return c;
  return poses.end();
}

replay::ReplaySummary run_replay(const fs::path& run, const fs::path& out) {
  replay::ReplayOptions o;
  o.run_dir = run.string();
  o.out_dir = out.string();
  replay::ReplaySummary s;
  std::string error;
  EXPECT_TRUE(replay::run_replay(o, s, error)) << error;
  return s;
}

uint64_t refused(const replay::ReplaySummary& s, fusion::InsRefusal r) {
  return s.counters.ins_refused[static_cast<size_t>(r)];
}

uint64_t refused_total(const replay::ReplaySummary& s) {
  uint64_t n = 0;
  for (const uint64_t k : s.counters.ins_refused) n += k;
  return n;
}

/// An ins.log line at absolute time `t_s`.
std::string stamped(double t_s, const std::string& sentence) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6f ", t_s);
  return buf + sentence;
}

/// A line for edit_ins_log at `t_s` from the first line (made absolute when written).
std::string at_relative(double t_s, const std::string& sentence) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "@%.6f ", t_s);
  return buf + sentence;
}

/// Rewrites ins.log of `run`: `edit(t, sample, lines)` sees every $GPFPD with its receive time
/// (`t_s` from the first line; `stamped` takes the same) and
/// returns the lines to write in its place (the sentence re-formatted with its checksum by
/// format_gpfpd, or the original, plus any injected ones).
using Editor = std::function<void(double t_s, const std::string& original, const fusion::InsSample& s, int week,
                                  std::vector<std::string>& lines)>;

/// Returns the receive time of the first line.
double edit_ins_log(const fs::path& run, const Editor& edit) {
  std::ifstream in(run / "ins.log");
  std::vector<std::string> out;
  std::string line;
  double t0 = -1;
  while (std::getline(in, line)) {
    const size_t sp = line.find(' ');
    const std::string sentence = sp == std::string::npos ? "" : line.substr(sp + 1);
    if (sentence.rfind("$GPFPD", 0) != 0) {
      out.push_back(line);
      continue;
    }
    if (t0 < 0) t0 = std::stod(line.substr(0, sp));
    const double t = std::stod(line.substr(0, sp)) - t0;
    ins::Fields f;
    std::string error;
    fusion::InsSample s;
    int week = 0;
    EXPECT_EQ(ins::open_sentence(sentence, f, error), ins::EnvelopeStatus::kOk) << error;
    if (ins::parse_gpfpd(f, ins::AttitudeSigns{}, s, week, error) != ins::ParseStatus::kOk) {
      out.push_back(line);
      continue;
    }
    std::vector<std::string> lines;
    edit(t, line, s, week, lines);
    for (auto& l : lines)
      if (l.rfind("@", 0) == 0) l = stamped(t0 + std::stod(l.substr(1, l.find(' ') - 1)), l.substr(l.find(' ') + 1));
    out.insert(out.end(), lines.begin(), lines.end());
  }
  in.close();
  std::ofstream o(run / "ins.log", std::ios::trunc);
  for (const auto& l : out) o << l << "\n";
  return t0;
}


class InsPlausibilityReplay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::remove_all(work_dir());
    sim::Scenario sc;
    std::string error;
    ASSERT_TRUE(sim::make_scenario("s-curve", sc, error)) << error;
    ASSERT_TRUE(test::simulate(sc, rig(), 1, (work_dir() / "s-curve").string(), error)) << error;
    clean() = run_replay(work_dir() / "s-curve", work_dir() / "s-curve-replay");
  }
  static void TearDownTestSuite() { fs::remove_all(work_dir()); }
  static replay::ReplaySummary& clean() {
    static replay::ReplaySummary s;
    return s;
  }
  static fs::path copy_run(const std::string& name) {
    const fs::path to = work_dir() / name;
    fs::copy(work_dir() / "s-curve", to, fs::copy_options::recursive);
    return to;
  }
};

TEST_F(InsPlausibilityReplay, AWholeSCurveRefusesNoSample) {
  EXPECT_GT(clean().counters.ins_samples, 5000u);
  EXPECT_EQ(refused_total(clean()), 0u);
  EXPECT_EQ(clean().counters.ins_steps_accepted, 0u);
}

TEST_F(InsPlausibilityReplay, ARandomWorldRefusesNoSample) {
  sim::Scenario sc;
  config::Config cfg;
  std::string error;
  ASSERT_TRUE(sim::make_random_scenario(7, 20, rig(), sc, cfg, error)) << error;
  ASSERT_TRUE(test::simulate(sc, cfg, 7, (work_dir() / "random").string(), error)) << error;
  const replay::ReplaySummary s = run_replay(work_dir() / "random", work_dir() / "random-replay");
  EXPECT_GT(s.counters.ins_samples, 500u);
  EXPECT_EQ(refused_total(s), 0u);
}

struct Spoil {
  double t_s;
  const char* what;
  std::function<void(fusion::InsSample&)> apply;
};

TEST_F(InsPlausibilityReplay, AbsurdSentencesAreRefusedAndTheValidPoseDoesNotMove) {
  const std::vector<Spoil> spoils = {
      {30, "altitude 99 999 m", [](fusion::InsSample& s) { s.altitude_m = 99999; }},
      {35, "heading +180", [](fusion::InsSample& s) { s.heading_deg = std::fmod(s.heading_deg + 180, 360); }},
      {40, "velocity 999 m/s", [](fusion::InsSample& s) { s.vn_mps = 999; }},
      {45, "latitude +0.001", [](fusion::InsSample& s) { s.latitude_deg += 0.001; }},
      {50, "roll +5 in one sample", [](fusion::InsSample& s) { s.roll_deg += 5; }},
  };
  const fs::path run = copy_run("spikes");
  size_t next = 0;
  edit_ins_log(run, [&](double t, const std::string& original, const fusion::InsSample& s, int week,
                        std::vector<std::string>& lines) {
    lines.push_back(original);
    if (next < spoils.size() && t >= spoils[next].t_s) {
      // One absurd sentence, well formed, right after the real one (its device time too: a copy
      // of the real one's time is dropped as out of order before any check).
      fusion::InsSample bad = s;
      bad.gps_time_s += 0.001;
      spoils[next].apply(bad);
      lines.push_back(at_relative(t + 0.001, ins::format_gpfpd(bad, week)));
      ++next;
    }
  });
  ASSERT_EQ(next, spoils.size());
  const replay::ReplaySummary s = run_replay(run, work_dir() / "spikes-replay");
  EXPECT_EQ(s.counters.ins_samples, clean().counters.ins_samples + spoils.size());
  EXPECT_EQ(refused_total(s), spoils.size());
  EXPECT_EQ(s.counters.ins_out_of_order, clean().counters.ins_out_of_order);
  EXPECT_EQ(refused(s, fusion::InsRefusal::kPositionStep), 2u);  // altitude, latitude
  EXPECT_EQ(refused(s, fusion::InsRefusal::kAttitudeStep), 2u);  // heading, roll
  EXPECT_EQ(refused(s, fusion::InsRefusal::kSpeed), 1u);
  EXPECT_EQ(s.counters.ins_jumps, clean().counters.ins_jumps);

  const auto a = read_poses(work_dir() / "s-curve-replay" / "poses.csv");
  const auto b = read_poses(work_dir() / "spikes-replay" / "poses.csv");
  size_t valid = 0, compared = 0;
  double worst_m = 0;
  for (const auto& [t, p] : b) {
    if (!(p.status & fusion::kStatusFusedValid)) continue;
    ++valid;
    const auto it = nearest(a, t);
    ASSERT_NE(it, a.end()) << "a pose at t " << t << " the clean replay has not";
    const double d = std::sqrt(std::pow(p.x - it->second.x, 2) + std::pow(p.y - it->second.y, 2) +
                               std::pow(p.z - it->second.z, 2));
    worst_m = std::max(worst_m, d);
    EXPECT_LE(d, p.std_max) << "t " << t;
    ++compared;
  }
  std::printf("spikes: %zu valid poses, largest move from the clean replay %.6f m\n", valid, worst_m);
  EXPECT_GT(compared, b.size() * 8 / 10);
}

TEST_F(InsPlausibilityReplay, APersistentStepIsNotValidUntilTheFixesConfirmIt) {
  constexpr double kStepS = 40, kStepM = 0.3;
  const fs::path run = copy_run("step");
  const double t0 = edit_ins_log(run, [&](double t, const std::string& original, const fusion::InsSample& s, int week,
                        std::vector<std::string>& lines) {
    if (t < kStepS) {
      lines.push_back(original);
      return;
    }
    // The INS re-aligned: from now on it reports 0.3 m higher than before.
    fusion::InsSample moved = s;
    moved.altitude_m += kStepM;
    lines.push_back(at_relative(t, ins::format_gpfpd(moved, week)));
  });
  const replay::ReplaySummary s = run_replay(run, work_dir() / "step-replay");
  EXPECT_EQ(s.counters.ins_steps_accepted, 1u);
  EXPECT_EQ(refused(s, fusion::InsRefusal::kPositionStep), 1u);
  EXPECT_GT(refused(s, fusion::InsRefusal::kUnconfirmedStep), 10u);

  const auto a = read_poses(work_dir() / "s-curve-replay" / "poses.csv");
  const auto b = read_poses(work_dir() / "step-replay" / "poses.csv");
  double first_valid_after_s = -1, last_valid_before_s = -1;
  size_t valid_after = 0;
  double worst_m = 0;
  for (const auto& [key, p] : b) {
    const double t = std::stod(key) - t0;
    const bool valid = p.status & fusion::kStatusFusedValid;
    if (t < kStepS && valid) last_valid_before_s = t;
    if (t < kStepS || !valid) continue;
    if (first_valid_after_s < 0) first_valid_after_s = t;
    ++valid_after;
    // Valid again at the right place: where the clean replay puts the machine (its own accuracy
    // is Table 1's), within the pose's std (a 3-D distance: sqrt(3) times the largest axis's).
    const auto it = nearest(a, key);
    if (it == a.end()) continue;
    const double d = std::sqrt(std::pow(p.x - it->second.x, 2) + std::pow(p.y - it->second.y, 2) +
                               std::pow(p.z - it->second.z, 2));
    worst_m = std::max(worst_m, d);
    EXPECT_LE(d, std::max(std::sqrt(3.0) * p.std_max, 0.01)) << "t " << t;
  }
  std::printf("step: valid until %.3f s, again from %.3f s; %zu valid poses after, largest distance %.4f m\n",
              last_valid_before_s, first_valid_after_s, valid_after, worst_m);
  ASSERT_GT(first_valid_after_s, 0) << "never valid again after the step";
  EXPECT_GT(last_valid_before_s, kStepS - 0.1);
  // Not valid while only the INS says so: at least step_confirm_s and the confirming fixes.
  EXPECT_GT(first_valid_after_s, kStepS + 0.3);
  // ... and not for long: the confirming fixes come at the LiDAR rate.
  EXPECT_LT(first_valid_after_s, kStepS + 5.0);
  EXPECT_GT(valid_after, 1000u);
}

TEST_F(InsPlausibilityReplay, AStalledLineWithLostSentencesIsNoStep) {
  // The serial path stalls for 2 s while the machine drives the S: a third of the sentences of the
  // stall are lost (the buffer overran), the rest are read at once when it resumes, 0.1 ms apart.
  // Stamped on their device time, they keep their real spacing: nothing is refused, the pose is
  // valid again soon after the stall's end and where the clean replay puts it.
  constexpr double kStallS = 30, kStallLenS = 2.0;
  const fs::path run = copy_run("stall");
  int held = 0;
  const double t0 = edit_ins_log(run, [&](double t, const std::string& original, const fusion::InsSample&, int,
                                          std::vector<std::string>& lines) {
    if (t < kStallS || t >= kStallS + kStallLenS) {
      lines.push_back(original);
      return;
    }
    if (t < kStallS + 0.5 * kStallLenS && t >= kStallS + 0.5 * kStallLenS - 0.67) return;  // lost
    const std::string sentence = original.substr(original.find(' ') + 1);
    lines.push_back(at_relative(kStallS + kStallLenS + 1e-4 * held++, sentence));
  });
  ASSERT_GT(held, 50);
  const replay::ReplaySummary s = run_replay(run, work_dir() / "stall-replay");
  EXPECT_EQ(refused_total(s), 0u);
  // On the device's clock the gap is the lost lines' 0.67 s: no silence, nothing restarted.
  EXPECT_EQ(s.counters.ins_restarts, 0u);
  EXPECT_EQ(s.counters.ins_clock_resets, 0u);
  const auto a = read_poses(work_dir() / "s-curve-replay" / "poses.csv");
  const auto b = read_poses(work_dir() / "stall-replay" / "poses.csv");
  double first_valid_after_s = -1, worst_m = 0, worst_sigma = 0;
  size_t compared = 0;
  for (const auto& [key, p] : b) {
    const double t = std::stod(key) - t0;
    if (t < kStallS + kStallLenS || !(p.status & fusion::kStatusFusedValid)) continue;
    if (first_valid_after_s < 0) first_valid_after_s = t;
    const auto it = nearest(a, key);
    if (it == a.end()) continue;
    const double d = std::sqrt(std::pow(p.x - it->second.x, 2) + std::pow(p.y - it->second.y, 2) +
                               std::pow(p.z - it->second.z, 2));
    worst_m = std::max(worst_m, d);
    worst_sigma = std::max(worst_sigma, d / std::max(p.std_max, 1e-3));
    ++compared;
  }
  std::printf("stall: %d sentences read at once, valid again %.3f s after, %zu valid poses after, largest distance "
              "from the clean replay %.4f m (%.2f std)\n",
              held, first_valid_after_s - (kStallS + kStallLenS), compared, worst_m, worst_sigma);
  ASSERT_GT(first_valid_after_s, 0) << "never valid again after the stall";
  // The fixes of the stall found no INS to be joined with; the next ones restore validity.
  EXPECT_LT(first_valid_after_s, kStallS + kStallLenS + 2.0);
  EXPECT_GT(compared, 1000u);
  EXPECT_LT(worst_m, 0.02);

  // The earlier form, stamped on receipt (fusion.ins_device_time: false): the backlog, 0.1 ms apart
  // on the host, looks like motions no machine makes.
  const fs::path receipt = work_dir() / "stall-receipt";
  fs::copy(run, receipt, fs::copy_options::recursive);
  std::string text;
  {
    std::ifstream in(receipt / "config.yaml");
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  const auto at = text.find("ins_device_time: true");
  ASSERT_NE(at, std::string::npos) << "the run's config.yaml names fusion.ins_device_time";
  text.replace(at, std::string("ins_device_time: true").size(), "ins_device_time: false");
  std::ofstream(receipt / "config.yaml", std::ios::trunc) << text;
  const replay::ReplaySummary r = run_replay(receipt, work_dir() / "stall-receipt-replay");
  std::printf("stall stamped on receipt: %llu samples refused\n", static_cast<unsigned long long>(refused_total(r)));
  EXPECT_GT(refused_total(r), 10u);
}

}  // namespace
}  // namespace rhpos
