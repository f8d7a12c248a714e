/// The configuration loader on arbitrary text: every input ends in a Config or in errors, never a crash.
#include <cstdint>
#include <string>

#include "config/loader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto result = rhpos::config::load_config_text(text, "fuzz");
  if (result.ok()) {
    // A configuration that loads must print and load again to the same values.
    const std::string dumped = rhpos::config::dump_config(result.config);
    const auto again = rhpos::config::load_config_text(dumped, "dump");
    if (!again.ok() || rhpos::config::dump_config(again.config) != dumped) __builtin_trap();
  } else {
    (void)rhpos::config::format_errors(result.errors, "fuzz");
  }
  return 0;
}
