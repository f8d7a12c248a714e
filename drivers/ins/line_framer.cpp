#include "drivers/ins/line_framer.hpp"

namespace rhpos::ins {

const char* line_flaw_name(LineFlaw f) {
  switch (f) {
    case LineFlaw::kNone: return "complete";
    case LineFlaw::kTruncated: return "truncated";
    case LineFlaw::kOverlong: return "overlong";
    case LineFlaw::kBadByte: return "bad byte";
  }
  return "?";
}

}  // namespace rhpos::ins
