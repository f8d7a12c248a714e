#pragma once
/// Offline decoding of a whole INS capture, as `rhpos ins-decode` and the golden tests do it:
/// - a raw serial capture (the bytes as received; gpsd-style `#` header lines are ignored), framed
///   exactly as the live reader frames the serial line, without receive times;
/// - a recorded run's ins.log (ins_log.hpp), each sentence with its receive time.
/// The format is told by the first line that is neither empty nor a `#` comment.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/ins/sentence_decoder.hpp"

namespace rhpos::ins {

enum class CaptureFormat : uint8_t { kRaw, kInsLog };

struct CaptureSummary {
  CaptureFormat format = CaptureFormat::kRaw;
  DecoderCounters counters;
  uint64_t comment_lines = 0;   ///< `#` lines ignored
  uint64_t garbage_bytes = 0;   ///< raw captures: bytes outside any sentence
  std::vector<std::string> first_errors;  ///< "line N: what" for the first kMaxErrors problems
  static constexpr size_t kMaxErrors = 20;
};

/// Called for every sentence line; `timed` is false for raw captures (Decoded::t_s is then NaN).
using CaptureRecordHandler = std::function<void(const Decoded& d, bool timed)>;

/// Decodes the capture held in `bytes`.
CaptureSummary decode_capture(std::string_view bytes, const DecoderOptions& options,
                              const CaptureRecordHandler& on_record = {});

/// Reads and decodes the file at `path`; nullopt with `error` naming the file when it cannot be read.
std::optional<CaptureSummary> decode_capture_file(const std::string& path, const DecoderOptions& options,
                                                  const CaptureRecordHandler& on_record, std::string& error);

/// The CSV of `rhpos ins-decode --csv`: one row per sentence line, empty cells where a value is absent.
std::string capture_csv_header();
std::string capture_csv_row(const Decoded& d, bool timed);

/// The JSON summary of `rhpos ins-decode --json` (docs/cli.md): sentences, used, no_fix, skipped,
/// bad_checksum, malformed, comment_lines, garbage_bytes, format, and `types` with the same counts
/// per sentence address.
std::string capture_summary_json(const CaptureSummary& s);

}  // namespace rhpos::ins
