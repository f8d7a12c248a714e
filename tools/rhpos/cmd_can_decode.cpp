// rhpos can-decode: the pose cycles in a CAN capture (pcap, LINKTYPE_CAN_SOCKETCAN), as CSV, for a check
// on site of what the PLC receives (tcpdump -i can0 -w, Wireshark, or rhposd's own pcap sink), with
// the guidance frames of each cycle when the capture has them.

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "drivers/can/pcap_reader.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

rhpos::cli::Spec spec() {
  rhpos::cli::Spec s;
  s.summary = "the rhpos pose cycles in a SocketCAN capture, as CSV";
  s.description =
      "Reads a CAN capture (pcap, LINKTYPE_CAN_SOCKETCAN: tcpdump -i can0 -w, Wireshark, or rhposd's own pcap "
      "sink) and writes one CSV row per complete pose cycle at the base id (can.md), to check on site what the "
      "PLC receives. When the capture has guidance frames (base id + 7..11), further columns carry the guidance "
      "of each cycle (empty when the cycle sent none, nan where a value is not known). Counts of other ids and "
      "broken cycles go to stderr.";
  s.positionals = {{"PCAP", "the CAN capture"}};
  s.options = {
      {.name = "base-id", .arg = "ID", .help = "11-bit id of the cycle's first frame, 0-0x7FA (decimal or 0x hex)",
       .default_value = "0x300"},
      {.name = "csv", .arg = "FILE", .help = "write the CSV here", .default_text = "stdout"}};
  s.examples = {"rhpos can-decode can.pcap --csv cycles.csv"};
  return s;
}

struct GuidanceScan {
  std::vector<can::DecodedGuidance> cycles;
  std::vector<int64_t> t_unix_ns;  ///< stamp of each cycle's first guidance frame
  uint64_t frames = 0;             ///< frames of the guidance ids, complete or not
  uint64_t broken = 0;             ///< of those, the ones that make no complete guidance cycle
};

bool guidance_id(uint32_t id, uint32_t base_id) {
  return id >= base_id + can::kFrameCount && id < base_id + can::kFrameCount + can::kGuidanceFrameCount;
}

/// The complete guidance cycles (five frames base_id + 7..11 in order, one alive counter, CRCs good),
/// as can::scan_cycles finds the pose's: frames of other ids between them are passed over.
GuidanceScan scan_guidance(const std::vector<can::StampedFrame>& frames, uint32_t base_id) {
  GuidanceScan scan;
  for (const auto& f : frames) scan.frames += guidance_id(f.frame.id, base_id) ? 1 : 0;
  size_t i = 0;
  while (i < frames.size()) {
    if (!guidance_id(frames[i].frame.id, base_id)) {
      ++i;
      continue;
    }
    can::GuidanceCycle c;
    size_t j = i, k = 0;
    for (; j < frames.size() && k < can::kGuidanceFrameCount; ++j) {
      const uint32_t fid = frames[j].frame.id;
      if (!guidance_id(fid, base_id)) continue;
      if (fid != base_id + can::kFrameCount + k) break;
      c[k++] = frames[j].frame;
    }
    if (k == can::kGuidanceFrameCount) {
      if (auto d = can::decode_guidance_cycle(c, base_id)) {
        scan.cycles.push_back(*d);
        scan.t_unix_ns.push_back(frames[i].t_unix_ns);
        i = j;
        continue;
      }
    }
    ++scan.broken;  // resynchronise on the next frame
    ++i;
  }
  return scan;
}

/// For each pose cycle, the index of its guidance cycle in `g` or -1: the first at or after the pose
/// cycle's stamp, not after the next one's, with the same alive counter. The publisher sends the
/// guidance right after the pose frames with the same stamp; a guidance cycle whose pose cycle broke
/// matches none (the alive counter differs from its neighbours').
std::vector<long> match_guidance(const can::CycleScan& pose, const GuidanceScan& g) {
  std::vector<long> match(pose.cycles.size(), -1);
  size_t next = 0;
  for (size_t i = 0; i < pose.cycles.size(); ++i) {
    const int64_t from = pose.t_unix_ns[i];
    const int64_t to = i + 1 < pose.cycles.size() ? pose.t_unix_ns[i + 1] : std::numeric_limits<int64_t>::max();
    while (next < g.cycles.size() && g.t_unix_ns[next] < from) ++next;
    for (size_t m = next; m < g.cycles.size() && g.t_unix_ns[m] <= to; ++m)
      if (g.cycles[m].alive == pose.cycles[i].alive) {
        match[i] = static_cast<long>(m);
        next = m + 1;
        break;
      }
  }
  return match;
}

int run(const rhpos::cli::Parsed& args) {
  uint32_t base_id = 0x300;
  if (args.has("base-id")) {
    const std::string text = args.get("base-id");
    char* end = nullptr;
    errno = 0;
    const unsigned long v = std::strtoul(text.c_str(), &end, 0);
    if (text.empty() || *end != '\0' || errno != 0 || v > 0x7FA) {
      std::fprintf(stderr, "rhpos can-decode: --base-id '%s' invalid, expected an 11-bit id 0-0x7FA (e.g. 0x300)\n",
                   text.c_str());
      return tool::kExitUserError;
    }
    base_id = static_cast<uint32_t>(v);
  }
  std::vector<can::StampedFrame> frames;
  uint64_t skipped = 0;
  std::string error;
  if (!can::read_can_pcap(args.positional[0], frames, skipped, error)) {
    std::fprintf(stderr, "rhpos can-decode: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  std::FILE* out = stdout;
  if (args.has("csv")) {
    out = std::fopen(args.get("csv").c_str(), "w");
    if (!out) {
      std::fprintf(stderr, "rhpos can-decode: cannot write %s: %s\n", args.get("csv").c_str(), std::strerror(errno));
      return tool::kExitUserError;
    }
  }
  const auto scan = can::scan_cycles(frames, base_id);
  const GuidanceScan guidance = scan_guidance(frames, base_id);
  const std::vector<long> match = match_guidance(scan, guidance);
  // The guidance columns only for a capture that has guidance: a pose-only capture reads as before.
  const bool with_guidance = !guidance.cycles.empty();
  std::fprintf(out, "t_unix_s,alive,heartbeat,x_m,y_m,z_m,yaw_deg,pitch_deg,roll_deg,vx_mps,vy_mps,vz_mps,"
                    "std_x_m,std_y_m,std_z_m,status,target_id,fix_age_s,units_moved,targets_disturbed%s\n",
               with_guidance ? ",guidance_status,chainage_m,lateral_offset_m,vertical_offset_m,heading_deviation_deg,"
                               "pitch_deviation_deg,predicted_lateral_m,predicted_vertical_m,std_offset_m,"
                               "head_chainage_m,head_lateral_m,head_vertical_m,head_profile_distance_m,head_std_m"
                             : "");
  size_t with_guidance_cycles = 0;
  for (size_t i = 0; i < scan.cycles.size(); ++i) {
    const auto& c = scan.cycles[i];
    std::fprintf(out, "%.6f,%u,%u,%.3f,%.3f,%.3f,%.2f,%.2f,%.2f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%u,%d,%.2f,%u,%u",
                 static_cast<double>(scan.t_unix_ns[i]) * 1e-9, c.alive, c.heartbeat, c.x_m, c.y_m, c.z_m,
                 c.yaw_deg, c.pitch_deg, c.roll_deg, c.vx_mps, c.vy_mps, c.vz_mps, c.std_x_m, c.std_y_m, c.std_z_m,
                 c.status, c.target_id, c.fix_age_s, c.units_moved, c.targets_disturbed);
    if (with_guidance && match[i] < 0) {
      std::fputs(",,,,,,,,,,,,,,", out);  // this cycle sent no guidance (or its frames broke)
    } else if (with_guidance) {
      const auto& g = guidance.cycles[static_cast<size_t>(match[i])];
      std::fprintf(out, ",%u,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f", g.status,
                   g.chainage_m, g.lateral_offset_m, g.vertical_offset_m, g.heading_deviation_deg,
                   g.pitch_deviation_deg, g.predicted_lateral_offset_m, g.predicted_vertical_offset_m, g.std_offset_m,
                   g.head_chainage_m, g.head_lateral_m, g.head_vertical_m, g.head_profile_distance_m, g.head_std_m);
      ++with_guidance_cycles;
    }
    std::fputc('\n', out);
  }
  if (out != stdout && std::fclose(out) != 0) {
    std::fprintf(stderr, "rhpos can-decode: writing %s failed: %s\n", args.get("csv").c_str(), std::strerror(errno));
    return tool::kExitUserError;
  }
  std::fprintf(stderr,
               "rhpos can-decode: %zu frames, %zu complete cycles at base id 0x%03X (%zu with guidance); %llu frames "
               "of other ids, %llu frames in broken cycles (bad CRC, missing or out-of-order frames), %llu records "
               "not CAN data frames\n",
               frames.size(), scan.cycles.size(), base_id, with_guidance_cycles,
               // scan_cycles counts the guidance ids among the others: they are ours.
               static_cast<unsigned long long>(scan.other_ids - guidance.frames),
               static_cast<unsigned long long>(scan.broken + guidance.broken),
               static_cast<unsigned long long>(skipped));
  if (args.has("csv")) cli::print_wrote(args.get("csv"));
  return tool::kExitOk;
}

const rhpos::tool::Registration reg("can-decode", spec(), &run);

}  // namespace
