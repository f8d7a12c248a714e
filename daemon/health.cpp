#include "daemon/health.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>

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

std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", x);
  return buf;
}

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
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
    appendf(line, " %.0f pkt/s %llu err", u.packets_per_s, static_cast<unsigned long long>(u.errors));
    if (u.revolutions_dropped)
      appendf(line, " %llu rev dropped", static_cast<unsigned long long>(u.revolutions_dropped));
    if (u.quiet) line += " QUIET";
    if (u.foreign_packets)
      appendf(line, " %llu foreign (last %s)", static_cast<unsigned long long>(u.foreign_packets),
              u.last_foreign_sender.c_str());
    if (u.sender_conflict) line += " SENDER CONFLICT";
    if (u.profile_mismatch) line += " PROFILE MISMATCH";
  }
  appendf(line, " | INS %.1f Hz %llu err", h.ins_rate_hz, static_cast<unsigned long long>(h.ins_errors));
  if (h.ins_lost) line += " LOST";
  uint64_t refused = 0;
  for (const uint64_t n : h.ins_refused) refused += n;
  if (refused) appendf(line, " %llu implausible", static_cast<unsigned long long>(refused));
  if (h.ins_steps_accepted) appendf(line, " %llu steps", static_cast<unsigned long long>(h.ins_steps_accepted));
  appendf(line, " | fixes %.1f/s", h.fix_rate_hz);
  if (h.last_fix_age_s < 0)
    line += ", none yet";
  else
    appendf(line, ", last %.2f s ago", h.last_fix_age_s);
  if (h.fixes_rejected) appendf(line, ", %llu rejected", static_cast<unsigned long long>(h.fixes_rejected));
  line += " | filter ";
  line += filter_mode_name(h.pose.status, h.poses);
  appendf(line, " | pose %.0f/s", h.pose_rate_hz);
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
  std::string j = "{";
  j += "\"uptime_s\":" + json_number(h.uptime_s);
  j += ",\"units\":[";
  for (size_t i = 0; i < h.units.size(); ++i) {
    const auto& u = h.units[i];
    if (i) j += ",";
    j += "{\"name\":" + json_string(u.name) + ",\"packets_per_s\":" + json_number(u.packets_per_s) +
         ",\"packets\":" + std::to_string(u.packets) + ",\"errors\":" + std::to_string(u.errors) +
         ",\"revolutions\":" + std::to_string(u.revolutions) +
         ",\"revolutions_dropped\":" + std::to_string(u.revolutions_dropped) +
         ",\"quiet\":" + (u.quiet ? "true" : "false") +
         ",\"foreign_packets\":" + std::to_string(u.foreign_packets) +
         ",\"last_foreign_sender\":" + (u.last_foreign_sender.empty() ? "null" : json_string(u.last_foreign_sender)) +
         ",\"sender_conflicts\":" + std::to_string(u.sender_conflicts) +
         ",\"sender_conflict\":" + (u.sender_conflict ? "true" : "false") +
         ",\"profile_mismatch\":" + (u.profile_mismatch ? "true" : "false") + "}";
  }
  j += "],\"ins\":{\"rate_hz\":" + json_number(h.ins_rate_hz) + ",\"samples\":" + std::to_string(h.ins_samples) +
       ",\"errors\":" + std::to_string(h.ins_errors) + ",\"dropped\":" + std::to_string(h.ins_dropped) +
       ",\"lost\":" + (h.ins_lost ? "true" : "false");
  // Every reason, zero or not, so a monitor can read a fixed set of keys.
  j += ",\"refused\":{";
  uint64_t refused = 0;
  for (size_t i = 1; i < fusion::kInsRefusalCount; ++i) {
    refused += h.ins_refused[i];
    j += std::string(i > 1 ? "," : "") + "\"" + fusion::ins_refusal_name(static_cast<fusion::InsRefusal>(i)) +
         "\":" + std::to_string(h.ins_refused[i]);
  }
  j += ",\"total\":" + std::to_string(refused) + "},\"steps_accepted\":" + std::to_string(h.ins_steps_accepted) +
       ",\"out_of_order\":" + std::to_string(h.ins_out_of_order) + ",\"restarts\":" + std::to_string(h.ins_restarts) +
       ",\"clock_resets\":" + std::to_string(h.ins_clock_resets) +
       ",\"time_outliers\":" + std::to_string(h.ins_time_outliers) + "}";
  j += ",\"fixes\":{\"rate_hz\":" + json_number(h.fix_rate_hz) + ",\"count\":" + std::to_string(h.fixes) +
       ",\"rejected\":" + std::to_string(h.fixes_rejected) + ",\"dropped\":" + std::to_string(h.fixes_dropped) +
       ",\"last_fix_age_s\":" + (h.last_fix_age_s < 0 ? std::string("null") : json_number(h.last_fix_age_s)) + "}";
  j += ",\"controller\":{\"selected_target\":" + std::to_string(h.selected_target) +
       ",\"reinitialisations\":" + std::to_string(h.reinitialisations) + "}";
  const auto& p = h.pose;
  j += ",\"filter_mode\":" + json_string(filter_mode_name(p.status, h.poses));
  j += ",\"pose\":{\"count\":" + std::to_string(h.poses) + ",\"rate_hz\":" + json_number(h.pose_rate_hz) +
       ",\"t_s\":" + json_number(p.t_s) + ",\"x_m\":" + json_number(p.x_m) + ",\"y_m\":" + json_number(p.y_m) +
       ",\"z_m\":" + json_number(p.z_m) + ",\"yaw_deg\":" + json_number(p.yaw_deg) +
       ",\"pitch_deg\":" + json_number(p.pitch_deg) + ",\"roll_deg\":" + json_number(p.roll_deg) +
       ",\"std_x_m\":" + json_number(p.std_x_m) + ",\"std_y_m\":" + json_number(p.std_y_m) +
       ",\"std_z_m\":" + json_number(p.std_z_m) + ",\"status\":" + std::to_string(p.status) +
       ",\"target_id\":" + std::to_string(p.target_id) + ",\"fix_age_s\":" + json_number(p.fix_age_s) +
       ",\"sequence\":" + std::to_string(p.sequence) + "}";
  j += ",\"modbus\":{\"enabled\":" + std::string(h.modbus_enabled ? "true" : "false") +
       ",\"requests\":" + std::to_string(h.modbus_requests) + ",\"clients\":" + std::to_string(h.modbus_clients) +
       ",\"errors\":" + std::to_string(h.modbus_errors) + ",\"refused\":" + std::to_string(h.modbus_refused) +
       ",\"evicted\":" + std::to_string(h.modbus_evicted) + "}";
  j += ",\"can\":{\"enabled\":" + std::string(h.can_enabled ? "true" : "false") +
       ",\"frames\":" + std::to_string(h.can_frames) + ",\"errors\":" + std::to_string(h.can_errors) + "}";
  const auto& r = h.recording;
  j += ",\"recording\":{\"enabled\":" + std::string(r.enabled ? "true" : "false") +
       ",\"folder\":" + (r.folder.empty() ? std::string("null") : json_string(r.folder)) +
       ",\"paused\":" + (r.paused ? "true" : "false") +
       ",\"error\":" + (r.error.empty() ? std::string("null") : json_string(r.error)) +
       ",\"bytes_total\":" + std::to_string(r.bytes_total) + ",\"folders\":" + std::to_string(r.folders) +
       ",\"folders_deleted\":" + std::to_string(r.folders_deleted) + ",\"dropped\":" + std::to_string(r.dropped) +
       ",\"write_errors\":" + std::to_string(r.write_errors) + ",\"datagrams\":" + std::to_string(r.datagrams) +
       ",\"sentences\":" + std::to_string(r.sentences) + ",\"commands\":" + std::to_string(r.commands) +
       ",\"outputs\":" + std::to_string(r.outputs) + "}";
  j += ",\"data_path_allocations\":" + std::to_string(h.data_path_allocations);
  j += ",\"realtime\":" + json_string(h.realtime);
  j += ",\"reload\":{\"accepted\":" + std::to_string(h.reloads_accepted) +
       ",\"refused\":" + std::to_string(h.reloads_refused) + ",\"last\":" + json_string(h.last_reload) + "}";
  return j + "}";
}

}  // namespace rhpos::daemon
