// rhpos can-decode: the pose cycles in a CAN capture (pcap, LINKTYPE_CAN_SOCKETCAN), as CSV, for a check
// on site of what the PLC receives (tcpdump -i can0 -w, Wireshark, or rhposd's own pcap sink).

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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
      "PLC receives. Counts of other ids and broken cycles go to stderr.";
  s.positionals = {{"PCAP", "the CAN capture"}};
  s.options = {
      {.name = "base-id", .arg = "ID", .help = "11-bit id of the cycle's first frame, 0-0x7FA (decimal or 0x hex)",
       .default_value = "0x300"},
      {.name = "csv", .arg = "FILE", .help = "write the CSV here", .default_text = "stdout"}};
  s.examples = {"rhpos can-decode can.pcap --csv cycles.csv"};
  return s;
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
  std::fprintf(out, "t_unix_s,alive,heartbeat,x_m,y_m,z_m,yaw_deg,pitch_deg,roll_deg,vx_mps,vy_mps,vz_mps,"
                    "std_x_m,std_y_m,std_z_m,status,target_id,fix_age_s,units_moved,targets_disturbed\n");
  for (size_t i = 0; i < scan.cycles.size(); ++i) {
    const auto& c = scan.cycles[i];
    std::fprintf(out, "%.6f,%u,%u,%.3f,%.3f,%.3f,%.2f,%.2f,%.2f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%u,%d,%.2f,%u,%u\n",
                 static_cast<double>(scan.t_unix_ns[i]) * 1e-9, c.alive, c.heartbeat, c.x_m, c.y_m, c.z_m,
                 c.yaw_deg, c.pitch_deg, c.roll_deg, c.vx_mps, c.vy_mps, c.vz_mps, c.std_x_m, c.std_y_m, c.std_z_m,
                 c.status, c.target_id, c.fix_age_s, c.units_moved, c.targets_disturbed);
  }
  if (out != stdout && std::fclose(out) != 0) {
    std::fprintf(stderr, "rhpos can-decode: writing %s failed: %s\n", args.get("csv").c_str(), std::strerror(errno));
    return tool::kExitUserError;
  }
  std::fprintf(stderr,
               "rhpos can-decode: %zu frames, %zu complete cycles at base id 0x%03X; %llu frames of other ids, "
               "%llu frames in broken cycles (bad CRC, missing or out-of-order frames), %llu records not CAN "
               "data frames\n",
               frames.size(), scan.cycles.size(), base_id, static_cast<unsigned long long>(scan.other_ids),
               static_cast<unsigned long long>(scan.broken), static_cast<unsigned long long>(skipped));
  if (args.has("csv")) cli::print_wrote(args.get("csv"));
  return tool::kExitOk;
}

const rhpos::tool::Registration reg("can-decode", spec(), &run);

}  // namespace
