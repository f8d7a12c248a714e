// rhposd's black box (daemon/black_box.hpp), driven by hand on one thread: what a run folder holds,
// the ring kept within recording.max_total_mib, a disk without room, and nothing it did not make
// ever deleted.
#include "daemon/black_box.hpp"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "config/clock.hpp"
#include "config/logging.hpp"
#include "drivers/ins/ins_log.hpp"
#include "drivers/lidar/pcap.hpp"
#include "fusion/localizer/publication.hpp"

namespace rhpos::daemon {
namespace {

namespace fs = std::filesystem;

class FakeDisk : public BlackBox::Disk {
 public:
  explicit FakeDisk(uint64_t* free) : free_(free) {}
  uint64_t free_bytes(const fs::path&) const override { return *free_; }

 private:
  uint64_t* free_;
};

class BlackBoxTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("rhpos_black_box_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    config_.lidar.units.resize(3);
    for (int i = 0; i < 3; ++i) config_.lidar.units[static_cast<size_t>(i)].port = 2368 + 1000 * i;
    config_.recording.enabled = true;
    config_.recording.directory = (dir_ / "box").string();
    config_.recording.segment_s = 60;
    config_.recording.max_total_mib = 32;
    config_.recording.min_free_mib = 0;
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::vector<fs::path> folders() const {
    std::vector<fs::path> out;
    for (const auto& e : fs::directory_iterator(dir_ / "box"))
      if (e.is_directory() && e.path().filename().string().rfind("rhposd-", 0) == 0) out.push_back(e.path());
    std::sort(out.begin(), out.end());
    return out;
  }
  static uint64_t bytes_under(const fs::path& p) {
    uint64_t n = 0;
    for (const auto& e : fs::recursive_directory_iterator(p))
      if (e.is_regular_file()) n += e.file_size();
    return n;
  }

  fs::path dir_;
  config::Config config_;
  std::vector<uint8_t> payload_ = std::vector<uint8_t>(1206, 0xAB);
};

TEST_F(BlackBoxTest, AFolderHoldsEveryInputTheCommandsAndTheOutputs) {
  BlackBox box(config_, logging::get("test"));
  std::string error;
  ASSERT_TRUE(box.open(error)) << error;
  for (int i = 0; i < 30; ++i) box.on_datagram(static_cast<size_t>(i % 3), 100.0 + i * 0.001, payload_);
  box.on_sentence(100.01, "$GPFPD,2000,1.0,10,0,0,34,108,400,0,0,0,1.5,12,0B*5A");
  box.on_command(100.02, "select_target", 1);
  box.on_command(100.03, "reinitialise", 1);
  fusion::FusedPose p;
  p.t_s = 100.0;
  p.x_m = 1.5;
  p.sequence = 7;
  p.status = fusion::kStatusFusedValid;
  box.on_output(100.04, p);
  box.close(101.0);

  const auto f = folders();
  ASSERT_EQ(f.size(), 1u);
  for (const char* name : {"lidar.pcap", "ins.log", "commands.csv", "outputs.csv", "boom.csv", "config.yaml",
                           "manifest.yaml"})
    EXPECT_TRUE(fs::exists(f[0] / name)) << name;
  lidar::PcapReader pcap;
  ASSERT_TRUE(pcap.open((f[0] / "lidar.pcap").string(), error)) << error;
  lidar::PcapDatagram d;
  int n = 0, on_3368 = 0;
  while (pcap.next(d)) {
    ++n;
    EXPECT_EQ(d.payload.size(), payload_.size());
    if (d.dst_port == 3368) ++on_3368;
  }
  EXPECT_EQ(n, 30);
  EXPECT_EQ(on_3368, 10) << "each datagram on its unit's port: replay tells the unit by it";
  std::ifstream ins(f[0] / "ins.log");
  std::string line;
  std::getline(ins, line);
  EXPECT_EQ(line, ins::format_ins_log_line(100.01, "$GPFPD,2000,1.0,10,0,0,34,108,400,0,0,0,1.5,12,0B*5A"));
  std::ifstream commands(f[0] / "commands.csv");
  std::vector<std::string> rows;
  while (std::getline(commands, line)) rows.push_back(line);
  EXPECT_EQ(rows, (std::vector<std::string>{"t,command,value", "100.020000,select_target,1", "100.030000,reinitialise,1"}));
  std::ifstream outputs(f[0] / "outputs.csv");
  std::getline(outputs, line);
  EXPECT_EQ(line, fusion::kOutputsCsvHeader);
  std::getline(outputs, line);
  EXPECT_EQ(line.rfind("100.040000,7,100.000000,1.500000,", 0), 0u) << line;
  std::ifstream manifest(f[0] / "manifest.yaml");
  const std::string m((std::istreambuf_iterator<char>(manifest)), std::istreambuf_iterator<char>());
  EXPECT_NE(m.find("complete: true"), std::string::npos) << m;
  EXPECT_NE(m.find("lidar_datagrams: 30"), std::string::npos) << m;
  const RecordingHealth c = box.counters();
  EXPECT_EQ(c.datagrams, 30u);
  EXPECT_EQ(c.sentences, 1u);
  EXPECT_EQ(c.commands, 2u);
  EXPECT_EQ(c.outputs, 1u);
  EXPECT_EQ(c.dropped, 0u);
}

TEST_F(BlackBoxTest, TheRingStaysWithinItsBoundAndSparesWhatItDidNotMake) {
  fs::create_directories(dir_ / "box" / "keep-me");
  { std::ofstream(dir_ / "box" / "keep-me" / "notes.txt") << "the operator's own file\n"; }
  BlackBox box(config_, logging::get("test"));
  std::string error;
  ASSERT_TRUE(box.open(error)) << error;
  const uint64_t limit = 32ull * 1024 * 1024;
  double t = 1000;
  // 100 MiB of datagrams, three times the ring, in drains of 4000 (the queue holds 4096).
  uint64_t max_seen = 0;
  for (int round = 0; round < 22; ++round) {
    for (int i = 0; i < 4000; ++i, t += 0.0004) box.on_datagram(static_cast<size_t>(i % 3), t, payload_);
    box.drain(t);
    max_seen = std::max(max_seen, bytes_under(dir_ / "box"));
  }
  box.close(t);
  EXPECT_LE(max_seen, limit) << "the black box's folders exceeded recording.max_total_mib";
  EXPECT_LE(bytes_under(dir_ / "box"), limit);
  const RecordingHealth c = box.counters();
  EXPECT_GT(c.folders_deleted, 0u);
  EXPECT_EQ(c.dropped, 0u);
  EXPECT_EQ(c.datagrams, 22u * 4000u);
  EXPECT_TRUE(fs::exists(dir_ / "box" / "keep-me" / "notes.txt")) << "a folder it did not make was deleted";
  // The newest folders are the ones kept.
  const auto f = folders();
  ASSERT_GE(f.size(), 2u);
  char newest[16];
  std::snprintf(newest, sizeof newest, "rhposd-%06llu", static_cast<unsigned long long>(c.folders));
  EXPECT_EQ(f.back().filename().string().substr(0, 13), newest);
}

TEST_F(BlackBoxTest, ANewFolderEverySegmentLosesNothingBetweenThem) {
  BlackBox box(config_, logging::get("test"));
  std::string error;
  ASSERT_TRUE(box.open(error)) << error;
  const double t0 = clock::monotonic_s();
  int pushed = 0;
  for (int minute = 0; minute < 3; ++minute) {
    for (int i = 0; i < 100; ++i, ++pushed) box.on_datagram(0, t0 + minute * 61.0 + i * 0.01, payload_);
    box.drain(t0 + minute * 61.0 + 1.0);  // segment_s 60: the folder ends here after the first minute
  }
  box.close(t0 + 200);
  const RecordingHealth c = box.counters();
  EXPECT_EQ(c.folders, 3u);
  EXPECT_EQ(c.dropped, 0u);
  uint64_t in_files = 0;
  for (const auto& f : folders()) {
    lidar::PcapReader pcap;
    ASSERT_TRUE(pcap.open((f / "lidar.pcap").string(), error)) << error;
    for (lidar::PcapDatagram d; pcap.next(d);) ++in_files;
  }
  EXPECT_EQ(in_files, static_cast<uint64_t>(pushed));
}

TEST_F(BlackBoxTest, NoRoomOnTheDiskPausesRecordingAndItResumes) {
  uint64_t free_bytes = 100ull * 1024 * 1024 * 1024;
  config_.recording.min_free_mib = 512;
  BlackBox box(config_, logging::get("test"));
  box.set_disk(std::make_unique<FakeDisk>(&free_bytes));
  std::string error;
  ASSERT_TRUE(box.open(error)) << error;
  box.on_datagram(0, 1.0, payload_);
  box.drain(1.0);
  EXPECT_EQ(box.counters().datagrams, 1u);
  // The file system fills up (something else writes): the folder ends, nothing of its own is left
  // to delete but the one just ended, and recording pauses rather than fill the disk.
  free_bytes = 100ull * 1024 * 1024;
  box.on_datagram(0, 2.5, payload_);
  box.drain(2.5);
  box.on_datagram(0, 3.0, payload_);
  box.drain(3.0);
  RecordingHealth c = box.counters();
  EXPECT_TRUE(c.paused);
  EXPECT_TRUE(c.folder.empty());
  EXPECT_GE(c.dropped, 1u) << "inputs while paused are counted";
  // Room again: recording resumes in a new folder after the retry delay.
  free_bytes = 100ull * 1024 * 1024 * 1024;
  box.drain(20.0);
  box.on_datagram(0, 20.1, payload_);
  box.drain(20.1);
  c = box.counters();
  EXPECT_FALSE(c.paused);
  EXPECT_FALSE(c.folder.empty());
  EXPECT_EQ(c.datagrams, 3u);
}

TEST_F(BlackBoxTest, AnUnwritableDirectoryIsAMessageNamingTheKey) {
  config_.recording.directory = "/proc/rhpos-black-box";
  BlackBox box(config_, logging::get("test"));
  std::string error;
  EXPECT_FALSE(box.open(error));
  EXPECT_NE(error.find("recording.directory"), std::string::npos) << error;
  EXPECT_NE(error.find("/proc/rhpos-black-box"), std::string::npos) << error;
}

TEST_F(BlackBoxTest, AnOversizedInputIsDroppedAndCounted) {
  BlackBox box(config_, logging::get("test"));
  std::string error;
  ASSERT_TRUE(box.open(error)) << error;
  const std::vector<uint8_t> jumbo(BlackBox::kDatagramBytes + 1, 0);
  box.on_datagram(0, 1.0, jumbo);
  box.on_sentence(1.0, std::string(BlackBox::kLineBytes + 1, 'x'));
  box.on_datagram(7, 1.0, payload_);  // no such unit
  box.drain(1.0);
  const RecordingHealth c = box.counters();
  EXPECT_EQ(c.dropped, 3u);
  EXPECT_EQ(c.datagrams, 0u);
  EXPECT_EQ(c.sentences, 0u);
}

}  // namespace
}  // namespace rhpos::daemon
