// rhpos ins-decode: decodes an INS serial capture or a recorded run's ins.log, for a check on site
// and for the golden tests; per sentence CSV and a JSON summary of what was used, skipped and why.

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "drivers/ins/capture.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

cli::Spec spec() {
  cli::Spec s;
  s.summary = "decodes an INS serial capture or a run's ins.log";
  s.description =
      "Decodes an INS serial capture (raw bytes) or a recorded run's ins.log: every sentence, whether it was used, "
      "skipped and why, with counts per sentence type on stdout and the first errors on stderr.";
  s.positionals = {{"LOG", "the capture or ins.log"}};
  s.options = {
      {.name = "protocol", .arg = "P", .help = "sentences to read: gpfpd ($GPFPD, $GTIMU), nmea or all",
       .default_value = "all"},
      {.name = "csv", .arg = "FILE", .help = "write one row per sentence"},
      {.name = "json", .arg = "FILE", .help = "write the summary as JSON"},
      {.name = "flip-pitch", .help = "negate the INS pitch (ins.flip_pitch)"},
      {.name = "flip-roll", .help = "negate the INS roll (ins.flip_roll)"}};
  s.examples = {"rhpos ins-decode RUN/ins.log --json ins.json"};
  return s;
}

int run(const rhpos::cli::Parsed& args) {
  ins::DecoderOptions options;  // default: every sentence this reader knows
  const std::string protocol = args.get("protocol");
  if (protocol == "gpfpd") {
    options.nmea = false;
  } else if (protocol == "nmea") {
    options.gpfpd = options.gtimu = false;
  } else if (protocol != "all") {
    std::fprintf(stderr, "rhpos ins-decode: --protocol '%s' unknown, expected gpfpd, nmea or all\n", protocol.c_str());
    return tool::kExitUserError;
  }
  options.signs = {args.has("flip-pitch"), args.has("flip-roll")};

  std::ofstream csv;
  if (args.has("csv")) {
    csv.open(args.get("csv"), std::ios::binary | std::ios::trunc);
    if (!csv) {
      std::fprintf(stderr, "rhpos ins-decode: cannot write the CSV file %s\n", args.get("csv").c_str());
      return tool::kExitUserError;
    }
    csv << ins::capture_csv_header() << '\n';
  }
  std::string error;
  const auto summary = ins::decode_capture_file(
      args.positional[0], options,
      [&](const ins::Decoded& d, bool timed) {
        if (csv.is_open()) csv << ins::capture_csv_row(d, timed) << '\n';
      },
      error);
  if (!summary) {
    std::fprintf(stderr, "rhpos ins-decode: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  if (csv.is_open()) {
    csv.close();
    if (!csv) {
      std::fprintf(stderr, "rhpos ins-decode: writing %s failed\n", args.get("csv").c_str());
      return tool::kExitUserError;
    }
  }
  if (args.has("json")) {
    std::ofstream json(args.get("json"), std::ios::binary | std::ios::trunc);
    json << ins::capture_summary_json(*summary);
    json.close();
    if (!json) {
      std::fprintf(stderr, "rhpos ins-decode: cannot write the JSON file %s\n", args.get("json").c_str());
      return tool::kExitUserError;
    }
  }
  for (const auto& e : summary->first_errors) std::fprintf(stderr, "%s: %s\n", args.positional[0].c_str(), e.c_str());
  const auto& t = summary->counters.total;
  std::printf("%s (%s): %llu sentences: %llu used, %llu no fix, %llu skipped, %llu bad checksum, %llu malformed; "
              "%llu comment lines, %llu garbage bytes\n",
              args.positional[0].c_str(), summary->format == ins::CaptureFormat::kInsLog ? "ins.log" : "raw capture",
              static_cast<unsigned long long>(t.sentences), static_cast<unsigned long long>(t.used),
              static_cast<unsigned long long>(t.no_fix), static_cast<unsigned long long>(t.skipped),
              static_cast<unsigned long long>(t.bad_checksum), static_cast<unsigned long long>(t.malformed),
              static_cast<unsigned long long>(summary->comment_lines),
              static_cast<unsigned long long>(summary->garbage_bytes));
  for (const auto& [type, c] : summary->counters.by_type)
    std::printf("  %-8s %6llu sentences, %6llu used, %6llu no fix, %6llu skipped, %6llu bad checksum, %6llu malformed\n",
                type.c_str(), static_cast<unsigned long long>(c.sentences), static_cast<unsigned long long>(c.used),
                static_cast<unsigned long long>(c.no_fix), static_cast<unsigned long long>(c.skipped),
                static_cast<unsigned long long>(c.bad_checksum), static_cast<unsigned long long>(c.malformed));
  for (const char* f : {"csv", "json"})
    if (args.has(f)) cli::print_wrote(args.get(f));
  return tool::kExitOk;
}

const rhpos::tool::Registration reg("ins-decode", spec(), &run);

}  // namespace
