/// Replays files through a fuzz target's LLVMFuzzerTestOneInput without libFuzzer, so the seed corpus
/// and every past crash (tests/fuzz/regressions/<target>/) run in the ordinary test suite, under any
/// compiler and sanitizer. A crash or sanitizer report fails the test; the file being run is printed
/// first so the failing input is named.
/// usage: fuzz_<target>_replay DIR_OR_FILE... [--regressions DIR]
/// (the regressions folder may not exist yet: a target without past crashes has none)
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int main(int argc, char** argv) {
  std::vector<std::filesystem::path> files;
  for (int i = 1; i < argc; ++i) {
    const bool optional = std::string(argv[i]) == "--regressions" && i + 1 < argc;
    if (optional) ++i;
    const std::filesystem::path p(argv[i]);
    std::error_code ec;
    if (optional && !std::filesystem::exists(p, ec)) continue;
    if (std::filesystem::is_directory(p, ec)) {
      for (const auto& e : std::filesystem::directory_iterator(p))
        if (e.is_regular_file()) files.push_back(e.path());
    } else if (std::filesystem::is_regular_file(p, ec)) {
      files.push_back(p);
    } else {
      std::fprintf(stderr, "replay: %s: expected a file or a folder of inputs\n", argv[i]);
      return 2;
    }
  }
  if (files.empty()) {
    std::fprintf(stderr, "replay: no inputs given (expected the seed corpus folder)\n");
    return 2;
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.eof() && in.fail()) {
      std::fprintf(stderr, "replay: %s: cannot read\n", f.c_str());
      return 2;
    }
    std::printf("replay: %s (%zu bytes)\n", f.c_str(), bytes.size());
    std::fflush(stdout);
    // A copy in a buffer of its own, exactly sized, so an overread reaches the sanitizer's redzone.
    std::vector<uint8_t> input(bytes.begin(), bytes.end());
    static uint8_t empty_input = 0;  // libFuzzer never passes a null pointer, even for size 0
    LLVMFuzzerTestOneInput(input.empty() ? &empty_input : input.data(), input.size());
  }
  std::printf("replay: %zu inputs, no crash\n", files.size());
  return 0;
}
