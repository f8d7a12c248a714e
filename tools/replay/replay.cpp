#include "tools/replay/replay.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string_view>
#include <utility>
#include <vector>

#include "config/json.hpp"
#include "config/loader.hpp"
#include "config/localizer_params.hpp"
#include "fusion/guidance/guide.hpp"
#include "fusion/localizer/publication.hpp"
#include "drivers/ins/capture.hpp"
#include "drivers/lidar/pcap_source.hpp"
#include "tools/replay/replay_files.hpp"

namespace rhpos::replay {

namespace {

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f) std::fclose(f);
  }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

File open_out(const std::filesystem::path& p, std::string& error) {
  File f(std::fopen(p.c_str(), "w"));
  if (!f) error = "cannot write " + p.string();
  return f;
}

/// One INS record of ins.log, decoded.
struct InsEvent {
  double t_s;
  bool imu;
  fusion::InsSample nav;
  fusion::ImuSample raw;
};

}  // namespace

const char* frame_result(const perception::PerceptionCounters& before, const perception::PerceptionCounters& after) {
  if (after.fixes_found != before.fixes_found) {
    if (after.fixes_inconsistent != before.fixes_inconsistent) return "tracker_refused";
    if (after.fixes_units_disagree != before.fixes_units_disagree) return "units_disagree";
    return "fix";
  }
  // kNone (index 0) is never counted: a frame without scans changes no reason.
  for (size_t i = 1; i < after.no_fix_reason.size(); ++i)
    if (after.no_fix_reason[i] != before.no_fix_reason[i]) return perception::name(static_cast<perception::NoFixReason>(i));
  return "no_scans";
}


/// One row of the run's optional commands.csv: what the cutting controller wrote (Modbus 100, 101).
struct CommandEvent {
  double t_s = 0;
  bool reinitialise = false;
  bool acknowledge_targets = false;
  int target_id = 0;  ///< select_target: a surveyed id, 0 automatic
};

/// commands.csv (`t,command,value`; docs/formats.md), read as the untrusted file it is: at most
/// 1 MiB and 10 000 rows, times increasing, every row named in the error that refuses it.
bool read_commands(const std::filesystem::path& file, std::vector<CommandEvent>& out, std::string& error) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) return true;  // optional
  constexpr uintmax_t kMaxBytes = 1 << 20;
  constexpr size_t kMaxRows = 10000;
  const uintmax_t size = std::filesystem::file_size(file, ec);
  if (ec || size > kMaxBytes) {
    error = file.string() + ": " + (ec ? ec.message() : std::to_string(size) + " bytes, expected at most 1 MiB");
    return false;
  }
  std::ifstream in(file);
  std::string line;
  if (!std::getline(in, line) || line.rfind("t,command,value", 0) != 0) {
    error = file.string() + ":1: found '" + line.substr(0, 60) + "', expected the header 't,command,value'";
    return false;
  }
  for (int n = 2; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    const auto where = [&] { return file.string() + ":" + std::to_string(n) + ": "; };
    if (out.size() == kMaxRows) {
      error = where() + "more than 10000 commands";
      return false;
    }
    char name[32] = {0};
    double t = 0;
    int value = 0, used = 0;
    if (std::sscanf(line.c_str(), "%lf,%31[a-z_],%d%n", &t, name, &value, &used) != 3 ||
        used != static_cast<int>(line.size()) || !std::isfinite(t)) {
      error = where() + "found '" + line.substr(0, 60) + "', expected '<seconds>,select_target|reinitialise|acknowledge_targets,<integer>'";
      return false;
    }
    CommandEvent c;
    c.t_s = t;
    if (std::string(name) == "select_target" && value >= 0 && value <= 65535) {
      c.target_id = value;
    } else if (std::string(name) == "reinitialise" && value == 1) {
      c.reinitialise = true;
    } else if (std::string(name) == "acknowledge_targets" && value == 1) {
      c.acknowledge_targets = true;
    } else {
      error = where() + "found '" + std::string(name) + "," + std::to_string(value) +
              "', expected select_target with a target id (0: automatic), reinitialise,1 or acknowledge_targets,1";
      return false;
    }
    if (!out.empty() && t < out.back().t_s) {
      error = where() + "time " + std::to_string(t) + " before the previous row's; expected increasing times";
      return false;
    }
    out.push_back(c);
  }
  return true;
}

/// boom.csv (`t,slew_deg,lift_deg,stroke_m`; docs/formats.md): the boom readings the controller
/// wrote (Modbus 110..112), read as the untrusted file it is: at most 64 MiB and 2 million rows,
/// finite values, times increasing, every row named in the error that refuses it.
bool read_boom(const std::filesystem::path& file, std::vector<fusion::guidance::TimedBoomReading>& out,
               std::string& error) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) return true;  // optional
  constexpr uintmax_t kMaxBytes = 64u << 20;
  constexpr size_t kMaxRows = 2000000;
  const uintmax_t size = std::filesystem::file_size(file, ec);
  if (ec || size > kMaxBytes) {
    error = file.string() + ": " + (ec ? ec.message() : std::to_string(size) + " bytes, expected at most 64 MiB");
    return false;
  }
  std::ifstream in(file);
  std::string line;
  if (!std::getline(in, line) || line.rfind("t,slew_deg,lift_deg,stroke_m", 0) != 0) {
    error = file.string() + ":1: found '" + line.substr(0, 60) + "', expected the header 't,slew_deg,lift_deg,stroke_m'";
    return false;
  }
  for (int n = 2; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    const auto where = [&] { return file.string() + ":" + std::to_string(n) + ": "; };
    if (out.size() == kMaxRows) {
      error = where() + "more than 2000000 boom readings";
      return false;
    }
    double t = 0, slew = 0, lift = 0, stroke = 0;
    int used = 0;
    // A row of nan is a reading the daemon refused as outside the boom's travel.
    const bool parsed = std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf%n", &t, &slew, &lift, &stroke, &used) == 4 &&
                        used == static_cast<int>(line.size()) && std::isfinite(t);
    const bool refused = parsed && std::isnan(slew) && std::isnan(lift) && std::isnan(stroke);
    if (!parsed || (!refused && !(std::isfinite(slew) && std::isfinite(lift) && std::isfinite(stroke)))) {
      error = where() + "found '" + line.substr(0, 60) +
              "', expected '<seconds>,<slew deg>,<lift deg>,<stroke m>' (or '<seconds>,nan,nan,nan': refused)";
      return false;
    }
    if (!out.empty() && t < out.back().t_s) {
      error = where() + "time " + std::to_string(t) + " before the previous row's; expected increasing times";
      return false;
    }
    if (refused)
      out.push_back({{}, t, true});
    else
      out.push_back({{slew * fusion::kDegToRad, lift * fusion::kDegToRad, stroke}, t, false});
  }
  return true;
}

const char* outcome_name(fusion::FixOutcome o) {
  switch (o) {
    case fusion::FixOutcome::kAccepted: return "accepted";
    case fusion::FixOutcome::kRejectedGate: return "rejected_gate";
    case fusion::FixOutcome::kTooOld: return "too_old";
    case fusion::FixOutcome::kLidarOnly: return "lidar_only";
    case fusion::FixOutcome::kInFuture: return "in_future";
    case fusion::FixOutcome::kBadCovariance: return "bad_covariance";
    case fusion::FixOutcome::kNotSelected: return "not_selected";
  }
  return "?";
}

bool run_replay(const ReplayOptions& o, ReplaySummary& s, std::string& error) {
  namespace fs = std::filesystem;
  const fs::path run(o.run_dir), out(o.out_dir);
  std::error_code ec;
  if (!fs::is_directory(run, ec)) {
    error = o.run_dir + ": not a directory (expected a recorded run folder: lidar.pcap, ins.log, config.yaml)";
    return false;
  }
  const config::LoadResult loaded = config::load_config_file((run / "config.yaml").string());
  if (!loaded.ok()) {
    error = config::format_errors(loaded.errors, (run / "config.yaml").string());
    return false;
  }
  config::Config cfg = loaded.config;
  if (o.mode) cfg.fusion.mode = *o.mode;
  if (o.perception) cfg.perception.mode = *o.perception;
  if (cfg.fusion.mode == fusion::FilterMode::kStrapdown) cfg.ins.use_imu = true;
  if (cfg.survey.targets.empty()) {
    error = (run / "config.yaml").string() + ": survey.targets is empty (expected at least the tunnel origin target)";
    return false;
  }
  s.mode = fusion::name(cfg.fusion.mode);
  s.perception = perception::name(cfg.perception.mode);

  // INS: the whole log decoded up front (a few MB at most), in receive-time order.
  std::vector<InsEvent> ins;
  ins::DecoderOptions dopt = ins::DecoderOptions::from_config(cfg.ins);
  if (cfg.fusion.mode == fusion::FilterMode::kStrapdown) dopt.gtimu = true;
  const auto summary = ins::decode_capture_file(
      (run / "ins.log").string(), dopt,
      [&](const ins::Decoded& d, bool timed) {
        if (!timed || d.outcome != ins::Outcome::kUsed) return;
        if (d.has_nav) ins.push_back({d.t_s, false, d.nav, {}});
        if (d.has_imu) ins.push_back({d.t_s, true, {}, d.imu});
      },
      error);
  if (!summary) return false;
  if (summary->format != ins::CaptureFormat::kInsLog) {
    error = (run / "ins.log").string() + ": lines have no receive-time prefix (expected '<seconds>.<microseconds> <sentence>')";
    return false;
  }
  s.ins_lines = summary->counters.total.sentences;
  s.ins_used = summary->counters.total.used;
  s.ins_bad = summary->counters.total.bad_checksum + summary->counters.total.malformed;
  for (auto& e : ins) {
    e.nav.t_s = e.t_s;
    e.raw.t_s = e.t_s;
  }

  lidar::PcapSource pcap(cfg.lidar, cfg.logging.repeat_interval_s);
  if (!pcap.open((run / "lidar.pcap").string(), error)) return false;

  fs::create_directories(out, ec);
  if (ec) {
    error = "cannot create " + out.string() + ": " + ec.message();
    return false;
  }
  File poses_f = open_out(out / "poses.csv", error);
  if (!poses_f) return false;
  File fixes_f = open_out(out / "fixes.csv", error);
  if (!fixes_f) return false;
  File ins_f = open_out(out / "ins.csv", error);
  if (!ins_f) return false;
  File frames_f = open_out(out / "frames.csv", error);
  if (!frames_f) return false;
  File outputs_f = open_out(out / "outputs.csv", error);
  if (!outputs_f) return false;
  File guidance_f = open_out(out / "guidance.csv", error);
  if (!guidance_f) return false;
  for (const auto& [file, name] : {std::pair{poses_f.get(), "poses.csv"}, std::pair{outputs_f.get(), "outputs.csv"},
                                   std::pair{fixes_f.get(), "fixes.csv"}, std::pair{ins_f.get(), "ins.csv"},
                                   std::pair{frames_f.get(), "frames.csv"}, std::pair{guidance_f.get(), "guidance.csv"}})
    std::fprintf(file, "%s\n", csv_header(replay_file(name)).c_str());

  std::vector<CommandEvent> commands;
  if (!read_commands(run / "commands.csv", commands, error)) return false;
  std::vector<fusion::guidance::TimedBoomReading> boom;
  if (!read_boom(run / "boom.csv", boom, error)) return false;
  // Guidance on every output, as rhposd's ESKF thread computes it when it publishes.
  std::optional<fusion::guidance::Guide> guide;
  if (cfg.design.enabled || cfg.boom.enabled) {
    guide = fusion::guidance::Guide::build(cfg.design, cfg.boom, fusion::vec3(cfg.body.reference_point_m),
                                           cfg.fusion.fix_attitude_sigma_deg, error);
    if (!guide) {
      error = "guidance: " + error;
      return false;
    }
  }
  size_t next_boom = 0;  // the readings before it are taken, as rhposd takes each as it comes
  fusion::guidance::BoomTrack boom_track;
  // The two stages rhposd runs, here inline: perception with the prior of the moment, then fusion.
  perception::PerceptionStage stage(config::perception_stage_params(cfg));
  fusion::Localizer loc(config::localizer_params(cfg));
  std::vector<fusion::FusedPose> poses;
  std::vector<fusion::FixRecord> fixes;
  std::vector<fusion::InsRecord> ins_records;
  double last_pose_t = -1;
  bool any = false;
  // What the outputs carried: the daemon's publication policy, on the recording's receive times.
  fusion::Publication publication(config::publication_params(cfg));
  auto to_ns = [](double t_s) { return static_cast<int64_t>(std::llround(t_s * 1e9)); };
  auto write_output = [&](int64_t t_out_ns) {
    char row[512];
    fusion::format_output_row(row, sizeof row, static_cast<double>(t_out_ns) * 1e-9, publication.published());
    std::fprintf(outputs_f.get(), "%s\n", row);
    ++s.outputs;
    s.outputs_aged = publication.aged();
    if (guide) {
      const double t_out_s = static_cast<double>(t_out_ns) * 1e-9;
      while (next_boom < boom.size() && boom[next_boom].t_s <= t_out_s) boom_track.take(boom[next_boom++]);
      const fusion::guidance::GuidanceOutput g = guide->evaluate(publication.published(), &boom_track, t_out_s);
      fusion::guidance::format_guidance_row(row, sizeof row, t_out_s, g);
      std::fprintf(guidance_f.get(), "%s\n", row);
      ++s.guidance_rows;
    }
  };
  auto lidar_in_dispute = [&](double t_s) {
    for (size_t i = 0; i < pcap.unit_count(); ++i)
      if (pcap.unit(i).sender_conflict(t_s)) return true;
    return false;
  };
  // Nothing came between two inputs: the stale copies rhposd would have put out meanwhile.
  auto publish_stale_until = [&](double t_s) {
    const int64_t t_ns = to_ns(t_s);
    for (int64_t due = publication.next_stale_ns(); due < t_ns; due = publication.next_stale_ns()) {
      publication.on_idle(due);
      write_output(due);
    }
  };
  // fix_handed: the input was a frame whose fix perception handed to fusion; the pose goes out at
  // once, as on rhposd's ESKF thread after each fix it takes (applied now or deferred to its time).
  auto drain = [&](double t_event_s, bool fix_handed = false) {
    loc.take_poses(poses);
    loc.take_fixes(fixes);
    loc.take_ins(ins_records);
    const int64_t t_ns = to_ns(t_event_s);
    if (fix_handed && publication.wants_fix_pose(t_ns))
      if (const std::optional<fusion::FusedPose> p = loc.pose_now()) {
        publication.on_fix_pose(*p, t_ns, lidar_in_dispute(t_event_s));
        write_output(t_ns);
      }
    if (!poses.empty()) {
      publication.on_new_pose(poses.back(), t_ns, lidar_in_dispute(t_event_s));
      write_output(t_ns);
    } else if (publication.on_idle(t_ns)) {
      write_output(t_ns);
    }
    for (const auto& p : poses) {
      std::fprintf(poses_f.get(), "%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%u\n", p.t_s, p.x_m, p.y_m, p.z_m,
                   p.yaw_deg, p.pitch_deg, p.roll_deg, p.std_x_m, p.std_y_m, p.std_z_m, p.status);
      s.max_pose_age_s = std::max(s.max_pose_age_s, t_event_s - p.t_s);
      if (last_pose_t >= 0) s.max_pose_interval_s = std::max(s.max_pose_interval_s, p.t_s - last_pose_t);
      last_pose_t = p.t_s;
      if (!any) s.first_t_s = p.t_s;
      any = true;
      s.last_t_s = p.t_s;
      ++s.poses;
    }
    for (const auto& f : fixes) {
      std::fprintf(fixes_f.get(),
                   "%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%s,%.4f,%d,%.4f,%s,%d,%d,%.6f,%.6f,%.6f,%.6f,%.6f,"
                   "%.6f,%.6f,%.6g\n",
                   f.t_s, f.p_T_ref_m.x(), f.p_T_ref_m.y(), f.p_T_ref_m.z(), f.attitude_deg.yaw, f.attitude_deg.pitch,
                   f.attitude_deg.roll, f.std_m.x(), f.std_m.y(), f.std_m.z(), outcome_name(f.outcome), f.nis,
                   f.target_id, f.range_m, perception::to_string(f.method), f.rings, f.points, f.t_applied_s,
                   f.c_B_m.x(), f.c_B_m.y(), f.c_B_m.z(), f.fix_std_B_m.x(), f.fix_std_B_m.y(), f.fix_std_B_m.z(),
                   f.crlb_m);
      ++s.fixes;
    }
    for (const auto& r : ins_records)
      std::fprintf(ins_f.get(), "%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.5f,%X\n", r.t_s, r.p_T_ref_m.x(), r.p_T_ref_m.y(),
                   r.p_T_ref_m.z(), r.attitude_deg.yaw, r.attitude_deg.pitch, r.attitude_deg.roll,
                   static_cast<unsigned>(r.mode));
    poses.clear();
    fixes.clear();
    ins_records.clear();
  };

  // The controller's commands act where rhposd's ESKF thread takes them: between two inputs.
  size_t next_command = 0;
  auto apply_commands_until = [&](double t_s) {
    for (; next_command < commands.size() && commands[next_command].t_s <= t_s; ++next_command) {
      const CommandEvent& c = commands[next_command];
      if (c.acknowledge_targets) {
        loc.acknowledge_targets();
      } else if (c.reinitialise) {
        // The filter and the perception stage start over together, as on rhposd.
        loc.reinitialise();
        stage.restart();
      } else if (!loc.select_target(c.target_id)) {
        ++s.commands_refused;
        continue;
      }
      ++s.commands;
    }
  };
  size_t next_ins = 0;
  auto feed_ins_until = [&](double t_s) {
    for (; next_ins < ins.size() && ins[next_ins].t_s <= t_s; ++next_ins) {
      const InsEvent& e = ins[next_ins];
      publish_stale_until(e.t_s);
      apply_commands_until(e.t_s);
      if (e.imu)
        loc.on_imu(e.raw);
      else
        loc.on_ins(e.nav);
      drain(e.t_s);
    }
  };
  // Progress is measured on the INS log's span, known up front, in steps of a second of the run.
  const double run_start_s = ins.empty() ? 0 : ins.front().t_s;
  const double run_length_s = ins.empty() ? 0 : ins.back().t_s - run_start_s;
  double next_progress_s = 0;
  std::vector<perception::Revolution> done;
  const lidar::RevolutionSink sink = [&](perception::Revolution& r) { done.push_back(r); };
  while (pcap.step(sink)) {
    ++s.lidar_datagrams;
    const double t = pcap.last_time_s();
    feed_ins_until(t);
    publish_stale_until(t);
    apply_commands_until(t);
    if (o.on_progress && t - run_start_s >= next_progress_s) {
      o.on_progress(t - run_start_s, run_length_s);
      next_progress_s = t - run_start_s + 1.0;
    }
    for (auto& r : done) {
      // What the perception stage made of the frame this revolution completed (if it completed one),
      // read from its counters: the stage itself decides, the replay only writes it down.
      const double t_trigger_s = r.t_end_s;
      const perception::PerceptionCounters before = stage.counters();
      const perception::TargetFix* fix = stage.on_revolution(r, loc.prior());
      loc.set_units_moved(stage.unit_agreement().moved_mask());
      if (fix) loc.on_fix(*fix, stage.last_trigger_s());
      const perception::PerceptionCounters after = stage.counters();
      bool fix_handed = false;
      if (after.frames != before.frames) {
        const char* result = frame_result(before, after);
        std::fprintf(frames_f.get(), "%.6f,%s\n", t_trigger_s, result);
        fix_handed = std::string_view(result) == "fix";
        ++s.frames;
      }
      drain(t, fix_handed);
    }
    done.clear();
  }
  feed_ins_until(1e300);
  for (size_t i = 0; i < pcap.unit_count(); ++i) s.lidar_bad_packets += pcap.unit(i).counters().bad_packets();
  s.counters = loc.counters();
  s.perception_counters = stage.counters();
  s.units_moved = stage.unit_agreement().moved_mask();
  s.targets_disturbed = loc.targets_disturbed();
  if (!pcap.reader_error().empty() && s.lidar_datagrams == 0) {
    error = (run / "lidar.pcap").string() + ": " + pcap.reader_error();
    return false;
  }
  File sum = open_out(out / "summary.json", error);
  if (!sum) return false;
  const std::string js = summary_json(s);
  std::fputs(js.c_str(), sum.get());
  for (File* f : {&poses_f, &outputs_f, &fixes_f, &ins_f, &frames_f, &sum}) {
    if (std::fclose(f->release()) != 0) {
      error = "writing " + out.string() + " failed (disk full?)";
      return false;
    }
  }
  for (const auto& f : replay_files()) s.files.push_back((out / f.name).string());
  if (o.on_progress) o.on_progress(run_length_s, run_length_s);
  return true;
}

std::string summary_json(const ReplaySummary& s) {
  const auto& c = s.counters;
  const auto& pc = s.perception_counters;
  json::Value refused = json::Value::object();
  for (size_t i = 1; i < fusion::kInsRefusalCount; ++i)
    refused[fusion::ins_refusal_name(static_cast<fusion::InsRefusal>(i))] = c.ins_refused[i];
  const json::Value j = {
      {"mode", s.mode},
      {"perception", s.perception},
      {"poses", s.poses},
      {"outputs", s.outputs},
      {"outputs_aged", s.outputs_aged},
      {"guidance_rows", s.guidance_rows},
      {"fixes", s.fixes},
      {"first_t_s", json::number(s.first_t_s)},
      {"last_t_s", json::number(s.last_t_s)},
      {"output_rate_hz",
       json::number(s.last_t_s > s.first_t_s ? static_cast<double>(s.poses - 1) / (s.last_t_s - s.first_t_s) : 0.0)},
      {"max_pose_age_s", json::number(s.max_pose_age_s)},
      {"max_pose_interval_s", json::number(s.max_pose_interval_s)},
      {"ins_lines", s.ins_lines},
      {"ins_used", s.ins_used},
      {"ins_bad", s.ins_bad},
      {"lidar_datagrams", s.lidar_datagrams},
      {"lidar_bad_packets", s.lidar_bad_packets},
      {"revolutions", pc.revolutions},
      {"frames", pc.frames},
      {"fixes_found", pc.fixes_found},
      {"fixes_accepted", c.fixes_accepted},
      {"fixes_rejected", c.fixes_rejected},
      {"fixes_rejected_motion", c.fixes_rejected_motion},
      {"fixes_rejected_uninformative", c.fixes_rejected_uninformative},
      {"fixes_inconsistent", pc.fixes_inconsistent},
      {"fixes_units_disagree", pc.fixes_units_disagree},
      {"units_flagged_moved", pc.units_flagged_moved},
      {"units_moved", s.units_moved},
      {"targets_flagged_disturbed", c.targets_flagged_disturbed},
      {"targets_disturbed", s.targets_disturbed},
      {"fixes_too_old", c.fixes_too_old},
      {"fixes_without_ins", c.fixes_without_ins},
      {"ins_samples", c.ins_samples},
      {"ins_unusable", c.ins_unusable},
      {"imu_samples", c.imu_samples},
      {"zero_velocity_updates", c.zero_velocity_updates},
      {"handovers", c.handovers},
      {"companions_found", pc.companions_found},
      {"target_pairs", c.target_pairs},
      {"target_pairs_accepted", c.target_pairs_accepted},
      {"target_pairs_rejected", c.target_pairs_rejected},
      {"target_pairs_unusable", c.target_pairs_unusable},
      {"ins_refused", refused},
      {"ins_steps_accepted", c.ins_steps_accepted},
      {"ins_restarts", c.ins_restarts},
      {"commands", s.commands},
      {"commands_refused", s.commands_refused},
      {"fixes_not_selected", c.fixes_not_selected},
      {"reinitialisations", c.reinitialisations},
      {"ins_clock_resets", c.ins_clock_resets},
      {"ins_time_outliers", c.ins_time_outliers},
      {"no_fix_reason", pc.no_fix_reason}};
  return json::dump(j, 2) + "\n";
}

}  // namespace rhpos::replay
