#pragma once
/// The NMEA 0183 envelope shared by every INS sentence we read: `$<address>,<fields>*hh`.
///
/// Protocol notes (NMEA 0183 and the INS vendors that borrow its framing):
/// - A sentence starts with '$', its fields are separated by ',', and it ends with '*' followed by two
///   hex digits (upper or lower case accepted on input, upper case written) and CR LF on the wire.
/// - The checksum is the XOR of every byte strictly between '$' and '*'.
/// - The first field is the address: a two-letter talker ("GP", "GN", "IN", ...) and a sentence id
///   ("GGA", "HDT"), or a proprietary id starting with 'P' ("PASHR"), or a vendor word ("GPFPD", "GTIMU").
/// - NMEA limits a sentence to 82 characters; INS vendors do not ($GPFPD is about 115), so the
///   envelope accepts up to kMaxSentenceBytes.
/// - An empty field means "not available", never zero.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace rhpos::ins {

/// Longest sentence accepted, '$' to the checksum digits; longer lines are discarded as overlong.
constexpr size_t kMaxSentenceBytes = 256;
/// Most fields in one sentence (address included); more is malformed.
constexpr size_t kMaxFields = 40;

/// XOR of the bytes of `body` (the text between '$' and '*').
uint8_t nmea_checksum(std::string_view body);

/// "$" + body + "*" + two upper-case hex digits; no CR LF.
std::string finish_sentence(std::string_view body);

enum class EnvelopeStatus : uint8_t { kOk, kMalformed, kBadChecksum };

/// The fields of one sentence, views into the caller's buffer.
struct Fields {
  std::array<std::string_view, kMaxFields> field{};
  size_t count = 0;
  std::string_view address() const { return count ? field[0] : std::string_view{}; }
  /// Field i, or an empty view past the end (a missing trailing field reads as empty).
  std::string_view operator[](size_t i) const { return i < count ? field[i] : std::string_view{}; }
};

/// Checks the '$', the '*hh' and the checksum of `sentence` (no CR LF; trailing CR/LF tolerated)
/// and splits it into fields. On failure `error` says what was wrong and what was expected.
EnvelopeStatus open_sentence(std::string_view sentence, Fields& out, std::string& error);

/// Field parsers: the whole field must be consumed and the value finite; a leading '+' is allowed.
/// They return false on an empty or malformed field and leave `value` alone.
bool parse_number(std::string_view field, double& value);
bool parse_integer(std::string_view field, long& value);

enum class FieldRead : uint8_t { kOk, kEmpty, kBad };

/// Reads field `i` of `f` as a number in [lo, hi]. kEmpty for an empty (or missing) field; kBad
/// with `error` naming the field (`name`, of sentence `f.address()`), the text found and the range.
FieldRead read_ranged(const Fields& f, size_t i, const char* name, double lo, double hi, double& value,
                      std::string& error);

/// NMEA "ddmm.mmmm" / "dddmm.mmmm" plus hemisphere letter to signed degrees; false when either is
/// empty or malformed, the minutes reach 60, or the letter is not one of `positive`/`negative`.
bool parse_nmea_angle(std::string_view value, std::string_view hemisphere, char positive, char negative,
                      double& degrees);

/// NMEA "hhmmss.sss" to seconds of the day; false when empty or out of range.
bool parse_nmea_time(std::string_view field, double& seconds_of_day);

/// Writes seconds of the day as "hhmmss" plus `decimals` fraction digits (wraps at 24 h).
std::string format_nmea_time(double seconds_of_day, int decimals);

/// Writes signed degrees as "ddmm.mmmmmmm,N" (or dddmm for longitude: `degree_digits` = 3).
std::string format_nmea_angle(double degrees, int degree_digits, char positive, char negative,
                              int minute_decimals);

/// What a protocol parser made of a sentence whose envelope was fine.
enum class ParseStatus : uint8_t {
  kOk,         ///< the sample is filled and usable
  kNoFix,      ///< well-formed, but empty fields or the unit's status say there is nothing usable
  kMalformed,  ///< a field is out of range or unreadable; `error` says which
};

/// Sign conventions of installed units differ: the configured flips, applied by every attitude parser.
struct AttitudeSigns {
  bool flip_pitch = false;
  bool flip_roll = false;
};

}  // namespace rhpos::ins
