/// The serial line framer and the sentence decoder on arbitrary bytes, as the serial reader feeds
/// them: split at an input-chosen point to exercise partial reads.
#include <cstdint>
#include <string_view>

#include "drivers/ins/line_framer.hpp"
#include "drivers/ins/sentence_decoder.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  rhpos::ins::DecoderOptions options;
  options.signs.flip_pitch = data[0] & 1;
  options.signs.flip_roll = data[0] & 2;
  rhpos::ins::SentenceDecoder decoder(options);
  rhpos::ins::LineFramer framer;
  framer.set_skip_comment_lines(data[0] & 4);
  const std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  const size_t cut = bytes.empty() ? 0 : data[0] % (bytes.size() + 1);
  double t_s = 0;
  auto on_line = [&](std::string_view line, rhpos::ins::LineFlaw flaw) {
    const auto& d = decoder.decode(line, t_s += 0.01, flaw);
    if (d.has_nav && d.nav.has_position && (d.nav.latitude_deg < -90 || d.nav.latitude_deg > 90)) __builtin_trap();
  };
  framer.feed(bytes.substr(0, cut), on_line);
  framer.feed(bytes.substr(cut), on_line);
  return 0;
}
