/// The pcap reader on arbitrary files: every input ends at its end or at a reported truncation.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "drivers/lidar/pcap.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/rhpos-fuzz-pcap-" + std::to_string(getpid()) + ".pcap";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  {
    rhpos::lidar::PcapReader reader;
    std::string error;
    if (reader.open(path, error)) {
      rhpos::lidar::PcapDatagram d;
      size_t bytes = 0;
      while (reader.next(d)) bytes += d.payload.size();
      (void)bytes;
    }
  }
  std::remove(path.c_str());  // no file left behind by a run
  return 0;
}
