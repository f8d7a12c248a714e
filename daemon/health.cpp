#include "daemon/health.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>

#include "config/json.hpp"

namespace rhpos::daemon {
namespace {

__attribute__((format(printf, 2, 3))) void appendf(std::string& out, const char* format, ...) {
  char buf[160];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buf, sizeof(buf), format, args);
  va_end(args);
  out += buf;
}

}  // namespace

std::string filter_mode_name(uint32_t s, uint64_t poses) {
  if (poses == 0) return "no pose";
  if (s & fusion::kStatusInitialising) return "initialising";
  if (s & fusion::kStatusLidarOnly) return "lidar-only";
  if (s & fusion::kStatusDeadReckoning) return "dead-reckoning";
  if (s & fusion::kStatusFusedValid) return (s & fusion::kStatusDegraded) ? "fused-degraded" : "fused";
  return "degraded";
}

std::string format_health_line(const Health& h) {
  std::string line;
  for (size_t i = 0; i < h.units.size(); ++i) {
    const auto& u = h.units[i];
    if (i) line += ", ";
    line += u.name;
    if (h.rates_measured)
      appendf(line, " %.0f pkt/s", u.packets_per_s);
    else
      line += " -- pkt/s";
    appendf(line, " %llu err", static_cast<unsigned long long>(u.errors));
    if (u.revolutions_dropped)
      appendf(line, " %llu rev dropped", static_cast<unsigned long long>(u.revolutions_dropped));
    if (u.quiet) line += " QUIET";
    if (u.foreign_packets)
      appendf(line, " %llu foreign (last %s)", static_cast<unsigned long long>(u.foreign_packets),
              u.last_foreign_sender.c_str());
    if (u.sender_conflict) line += " SENDER CONFLICT";
    if (u.profile_mismatch) line += " PROFILE MISMATCH";
    if (u.moved) line += " MOVED";
    else if (u.disagreeing) line += " DISAGREES";
  }
  if (h.rates_measured)
    appendf(line, " | INS %.1f Hz", h.ins_rate_hz);
  else
    line += " | INS -- Hz";
  appendf(line, " %llu err", static_cast<unsigned long long>(h.ins_errors));
  if (h.ins_lost) line += " LOST";
  for (int id : h.targets_disturbed) appendf(line, " | TARGET %d DISTURBED", id);
  uint64_t refused = 0;
  for (const uint64_t n : h.ins_refused) refused += n;
  if (refused) appendf(line, " %llu implausible", static_cast<unsigned long long>(refused));
  if (h.ins_steps_accepted) appendf(line, " %llu steps", static_cast<unsigned long long>(h.ins_steps_accepted));
  if (h.rates_measured)
    appendf(line, " | fixes %.1f/s", h.fix_rate_hz);
  else
    line += " | fixes --/s";
  if (h.last_fix_age_s < 0)
    line += ", none yet";
  else
    appendf(line, ", last %.2f s ago", h.last_fix_age_s);
  if (h.fixes_rejected) appendf(line, ", %llu rejected", static_cast<unsigned long long>(h.fixes_rejected));
  line += " | filter ";
  line += filter_mode_name(h.pose.status, h.poses);
  if (h.rates_measured)
    appendf(line, " | pose %.0f/s", h.pose_rate_hz);
  else
    line += " | pose --/s";
  if (h.poses)
    appendf(line, " x %.3f y %.3f z %.3f m yaw %.2f", h.pose.x_m, h.pose.y_m, h.pose.z_m, h.pose.yaw_deg);
  if (h.modbus_enabled)
    appendf(line, " | modbus %llu req %d cli %llu err", static_cast<unsigned long long>(h.modbus_requests),
            h.modbus_clients, static_cast<unsigned long long>(h.modbus_errors));
  else
    line += " | modbus off";
  if (h.can_enabled)
    appendf(line, " | can %llu tx %llu err", static_cast<unsigned long long>(h.can_frames),
            static_cast<unsigned long long>(h.can_errors));
  else
    line += " | can off";
  if (h.recording.enabled) {
    if (!h.recording.folder.empty())
      appendf(line, " | rec %.0f MiB", static_cast<double>(h.recording.bytes_total) / (1024.0 * 1024.0));
    else
      line += h.recording.paused ? " | rec PAUSED (disk)" : " | rec OFF (error)";
    if (h.recording.dropped) appendf(line, " %llu dropped", static_cast<unsigned long long>(h.recording.dropped));
  }
  if (h.reloads_accepted || h.reloads_refused)
    appendf(line, " | reloads %llu ok %llu refused", static_cast<unsigned long long>(h.reloads_accepted),
            static_cast<unsigned long long>(h.reloads_refused));
  return line;
}

std::string format_health_json(const Health& h) {
  // A rate before its first sampling interval is unknown, not zero.
  auto rate = [&h](double v) { return h.rates_measured ? json::number(v) : json::Value(); };
  using json::Value;
  Value units = Value::array();
  for (const auto& u : h.units)
    units.push_back({{"name", u.name},
                     {"packets_per_s", rate(u.packets_per_s)},
                     {"packets", u.packets},
                     {"errors", u.errors},
                     {"revolutions", u.revolutions},
                     {"revolutions_dropped", u.revolutions_dropped},
                     {"quiet", u.quiet},
                     {"foreign_packets", u.foreign_packets},
                     {"last_foreign_sender", u.last_foreign_sender.empty() ? Value() : Value(u.last_foreign_sender)},
                     {"sender_conflicts", u.sender_conflicts},
                     {"sender_conflict", u.sender_conflict},
                     {"profile_mismatch", u.profile_mismatch},
                     {"rig",
                      {{"moved", u.moved},
                       {"disagreeing", u.disagreeing},
                       {"disagreement_m", u.disagreement_m < 0 ? Value() : json::number(u.disagreement_m)},
                       {"comparisons", u.comparisons},
                       {"fix_rings", u.fix_rings < 0 ? Value() : Value(u.fix_rings)},
                       {"fix_points", u.fix_points < 0 ? Value() : Value(u.fix_points)}}}});
  // Every reason, zero or not, so a monitor can read a fixed set of keys.
  Value refused = Value::object();
  uint64_t refused_total = 0;
  for (size_t i = 1; i < fusion::kInsRefusalCount; ++i) {
    refused_total += h.ins_refused[i];
    refused[fusion::ins_refusal_name(static_cast<fusion::InsRefusal>(i))] = h.ins_refused[i];
  }
  refused["total"] = refused_total;
  Value disturbed = Value::array();
  for (int id : h.targets_disturbed) disturbed.push_back(id);
  const auto& p = h.pose;
  const auto& r = h.recording;
  const Value j = {
      {"uptime_s", json::number(h.uptime_s)},
      {"units", units},
      {"ins",
       {{"rate_hz", rate(h.ins_rate_hz)},
        {"samples", h.ins_samples},
        {"errors", h.ins_errors},
        {"dropped", h.ins_dropped},
        {"lost", h.ins_lost},
        {"refused", refused},
        {"steps_accepted", h.ins_steps_accepted},
        {"out_of_order", h.ins_out_of_order},
        {"restarts", h.ins_restarts},
        {"clock_resets", h.ins_clock_resets},
        {"time_outliers", h.ins_time_outliers}}},
      {"fixes",
       {{"rate_hz", rate(h.fix_rate_hz)},
        {"count", h.fixes},
        {"rejected", h.fixes_rejected},
        {"rejected_motion", h.fixes_rejected_motion},
        {"rejected_uninformative", h.fixes_rejected_uninformative},
        {"withheld_units_disagree", h.fixes_units_disagree},
        {"sphere",
         {{"radius_m", h.sphere.have_fix ? json::number(h.sphere.radius_m) : Value()},
          {"free_radius_m",
           h.sphere.have_fix && h.sphere.free_radius_m > 0 ? json::number(h.sphere.free_radius_m) : Value()},
          {"free_radius_sigma_m",
           h.sphere.have_fix && h.sphere.free_radius_m > 0 ? json::number(h.sphere.free_radius_sigma_m) : Value()},
          {"frames", h.sphere.frames},
          {"share_with_fix",
           h.sphere.frames ? json::number(static_cast<double>(h.sphere.fixes) / static_cast<double>(h.sphere.frames))
                           : Value()}}},
        {"dropped", h.fixes_dropped},
        {"last_fix_age_s", h.last_fix_age_s < 0 ? Value() : json::number(h.last_fix_age_s)}}},
      {"controller", {{"selected_target", h.selected_target}, {"reinitialisations", h.reinitialisations},
                      {"fixes_superseded", h.fixes_superseded}, {"acknowledgements", h.target_acknowledgements}}},
      {"targets",
       {{"disturbed", disturbed},
        {"flagged", h.targets_flagged_disturbed},
        {"pairs",
         {{"count", h.target_pairs}, {"accepted", h.target_pairs_accepted}, {"rejected", h.target_pairs_rejected}}}}},
      {"filter_mode", filter_mode_name(p.status, h.poses)},
      {"pose",
       {{"count", h.poses},
        {"aged", h.poses_aged},
        {"rate_hz", rate(h.pose_rate_hz)},
        {"t_s", json::number(p.t_s)},
        {"x_m", json::number(p.x_m)},
        {"y_m", json::number(p.y_m)},
        {"z_m", json::number(p.z_m)},
        {"yaw_deg", json::number(p.yaw_deg)},
        {"pitch_deg", json::number(p.pitch_deg)},
        {"roll_deg", json::number(p.roll_deg)},
        {"std_x_m", json::number(p.std_x_m)},
        {"std_y_m", json::number(p.std_y_m)},
        {"std_z_m", json::number(p.std_z_m)},
        {"status", p.status},
        {"target_id", p.target_id},
        {"fix_age_s", json::number(p.fix_age_s)},
        {"sequence", p.sequence}}},
      {"modbus",
       {{"enabled", h.modbus_enabled},
        {"requests", h.modbus_requests},
        {"clients", h.modbus_clients},
        {"errors", h.modbus_errors},
        {"refused", h.modbus_refused},
        {"evicted", h.modbus_evicted}}},
      {"can", {{"enabled", h.can_enabled}, {"frames", h.can_frames}, {"errors", h.can_errors}}},
      {"recording",
       {{"enabled", r.enabled},
        {"folder", r.folder.empty() ? Value() : Value(r.folder)},
        {"paused", r.paused},
        {"error", r.error.empty() ? Value() : Value(r.error)},
        {"bytes_total", r.bytes_total},
        {"folders", r.folders},
        {"folders_deleted", r.folders_deleted},
        {"dropped", r.dropped},
        {"write_errors", r.write_errors},
        {"datagrams", r.datagrams},
        {"sentences", r.sentences},
        {"commands", r.commands},
        {"outputs", r.outputs}}},
      {"data_path_allocations", h.data_path_allocations},
      {"realtime", h.realtime},
      {"reload", {{"accepted", h.reloads_accepted}, {"refused", h.reloads_refused}, {"last", h.last_reload}}}};
  return json::dump(j);
}

}  // namespace rhpos::daemon
