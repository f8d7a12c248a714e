#pragma once
/// One sentence line in, a sample (or a counted reason why not) out: verifies the envelope,
/// dispatches on the address to the protocol parsers (gpfpd.hpp, nmea.hpp), and counts every line
/// by outcome, in total and per sentence type. Used by the serial reader, `rhpos ins-decode` and
/// replay alike, so a capture decodes the same way live and offline.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "config/config.hpp"
#include "drivers/ins/line_framer.hpp"
#include "drivers/ins/nmea.hpp"
#include "drivers/ins/sentence.hpp"
#include "fusion/ins_sample.hpp"

namespace rhpos::ins {

/// Every line ends in exactly one of these.
enum class Outcome : uint8_t {
  kUsed,         ///< produced a sample (or an HDT heading)
  kNoFix,        ///< well-formed, nothing usable: empty fields, or the unit says it has no solution
  kSkipped,      ///< a valid sentence this configuration does not read (RMC, VTG, ZDA, ...)
  kBadChecksum,  ///< the XOR checksum does not match
  kMalformed,    ///< truncated, overlong, bad bytes, wrong field count or a field out of range
};
const char* outcome_name(Outcome o);

struct SentenceCounts {
  uint64_t sentences = 0, used = 0, no_fix = 0, skipped = 0, bad_checksum = 0, malformed = 0;
  void add(Outcome o);
};

struct DecoderCounters {
  SentenceCounts total;
  /// Per sentence address ("GPGGA", "PASHR", ...) in first-seen order; "?" for lines whose address
  /// cannot be read, and "other" once kMaxTypes distinct addresses were seen (line noise).
  std::vector<std::pair<std::string, SentenceCounts>> by_type;
  static constexpr size_t kMaxTypes = 32;
  const SentenceCounts* find(std::string_view type) const;
};

/// Which sentences are read; the rest are verified, skipped and counted.
struct DecoderOptions {
  bool gpfpd = true;   ///< $GPFPD
  bool gtimu = true;   ///< $GTIMU
  bool nmea = true;    ///< $--GGA, $PASHR, $--HDT
  AttitudeSigns signs;
  /// The configured protocol: gpfpd reads $GPFPD (and $GTIMU when use_imu), nmea reads GGA/PASHR/HDT.
  static DecoderOptions from_config(const config::Ins& ins);
};

/// The result of one line. Views and strings stay valid until the next decode().
struct Decoded {
  Outcome outcome = Outcome::kSkipped;
  std::string type;            ///< the sentence address, "?" when unreadable
  double t_s = 0;              ///< receive time given to decode()
  bool has_nav = false;        ///< nav is filled ($GPFPD, GGA, PASHR)
  fusion::InsSample nav;
  bool has_imu = false;        ///< imu is filled ($GTIMU)
  fusion::ImuSample imu;
  std::optional<double> true_heading_deg;  ///< $--HDT
  int gps_week = -1;           ///< $GPFPD/$GTIMU week, -1 when absent
  NmeaExtras nmea;             ///< GGA/PASHR time of day, fix quality, satellites
  fusion::InsMode mode = fusion::InsMode::kUnknown;  ///< the mode the sentence reported, even without a fix
  std::string error;           ///< why it was not used (no fix, malformed, bad checksum)
};

class SentenceDecoder {
 public:
  explicit SentenceDecoder(DecoderOptions options = {}) : options_(options) {}

  /// Decodes one framed line (no CR LF needed) received at `t_s`; `flaw` comes from the framer.
  const Decoded& decode(std::string_view line, double t_s, LineFlaw flaw = LineFlaw::kNone);

  /// Counts a line that never reached decode() (e.g. an ins.log line without a time prefix).
  const Decoded& reject(std::string_view line, double t_s, std::string error);

  const DecoderCounters& counters() const { return counters_; }
  const DecoderOptions& options() const { return options_; }

 private:
  const Decoded& finish(Outcome o);
  void set_type_from_line(std::string_view line);

  DecoderOptions options_;
  DecoderCounters counters_;
  Decoded d_;
  Fields fields_;
};

}  // namespace rhpos::ins
