#pragma once
/// Cuts a byte stream from a serial line (or a raw capture) into sentence lines.
///
/// A line starts at '$' and ends at CR or LF. The stream can start mid-sentence, lose bytes, carry
/// line noise, NULs from a glitching adapter, or lines far longer than any sentence; none of that
/// may cost more than the sentences it touches. So:
/// - bytes outside a '$' line are garbage (counted);
/// - a '$' inside a line ends the line there as truncated, and starts the next one;
/// - a byte that is not printable ASCII (NUL, control, 8-bit) ends the line as bad, then the rest
///   is dropped up to the next '$' or line end;
/// - a line longer than the limit is reported once as overlong and dropped up to the next '$' or
///   line end.
/// Partial reads are fine: the pending line is kept between feed() calls.

#include <cstdint>
#include <string>
#include <string_view>

#include "drivers/ins/sentence.hpp"

namespace rhpos::ins {

enum class LineFlaw : uint8_t {
  kNone,       ///< a complete line (not yet checked: the envelope does that)
  kTruncated,  ///< cut short by the next '$' or by the end of input
  kOverlong,   ///< longer than the framer's limit; the view holds its first bytes
  kBadByte,    ///< hit a byte that is not printable ASCII; the view holds the bytes before it
};

const char* line_flaw_name(LineFlaw f);

class LineFramer {
 public:
  explicit LineFramer(size_t max_line_bytes = kMaxSentenceBytes) : max_(max_line_bytes) { line_.reserve(max_ + 1); }

  /// Ignore lines whose first byte is '#' (the comment headers of gpsd-style capture files).
  void set_skip_comment_lines(bool on) { skip_comments_ = on; }

  /// Frames `bytes`; calls `on_line(std::string_view line, LineFlaw flaw)` for every line, in order.
  template <class OnLine>
  void feed(std::string_view bytes, OnLine&& on_line) {
    for (offset_ = 0; offset_ < bytes.size(); ++offset_) {
      const auto c = static_cast<unsigned char>(bytes[offset_]);
      const bool eol = c == '\r' || c == '\n';
      switch (state_) {
        case State::kIdle:
          if (c == '$') {
            begin_line();
          } else if (c == '#' && skip_comments_ && at_line_start_) {
            state_ = State::kComment;
          } else if (!eol) {
            ++garbage_bytes_;
          }
          break;
        case State::kInLine:
          if (eol) {
            on_line(std::string_view(line_), LineFlaw::kNone);
            state_ = State::kIdle;
          } else if (c == '$') {
            on_line(std::string_view(line_), LineFlaw::kTruncated);
            begin_line();
          } else if (c < 0x20 || c >= 0x7f) {
            on_line(std::string_view(line_), LineFlaw::kBadByte);
            state_ = State::kDiscard;
          } else if (line_.size() >= max_) {
            on_line(std::string_view(line_), LineFlaw::kOverlong);
            state_ = State::kDiscard;
          } else {
            line_ += static_cast<char>(c);
          }
          break;
        case State::kDiscard:
          if (c == '$') begin_line();
          else if (eol) state_ = State::kIdle;
          else ++garbage_bytes_;
          break;
        case State::kComment:
          if (eol) {
            ++comment_lines_;
            state_ = State::kIdle;
          }
          break;
      }
      at_line_start_ = eol;
    }
    offset_ = 0;
  }

  /// Inside an on_line callback of feed(): the index, in the bytes given to feed(), of the byte that
  /// ended the line (its CR/LF, the next '$', the bad byte, or the byte past the limit).
  size_t feed_offset() const { return offset_; }

  /// End of input (or the device closed): a pending line is reported as truncated and dropped.
  template <class OnLine>
  void finish(OnLine&& on_line) {
    if (state_ == State::kInLine) on_line(std::string_view(line_), LineFlaw::kTruncated);
    if (state_ == State::kComment) ++comment_lines_;
    state_ = State::kIdle;
    at_line_start_ = true;
  }

  uint64_t garbage_bytes() const { return garbage_bytes_; }
  uint64_t comment_lines() const { return comment_lines_; }

 private:
  enum class State : uint8_t { kIdle, kInLine, kDiscard, kComment };
  void begin_line() {
    line_.assign(1, '$');
    state_ = State::kInLine;
  }

  size_t max_;
  size_t offset_ = 0;
  std::string line_;
  State state_ = State::kIdle;
  bool at_line_start_ = true;
  bool skip_comments_ = false;
  uint64_t garbage_bytes_ = 0;
  uint64_t comment_lines_ = 0;
};

}  // namespace rhpos::ins
