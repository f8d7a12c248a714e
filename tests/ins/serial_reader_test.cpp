// The real serial reader on a pseudo-terminal: the test holds the master side and plays the INS;
// the reader opens the slave through a symlink the test controls, as it would /dev/ttyUSB0.
#include <gtest/gtest.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drivers/ins/gpfpd.hpp"
#include "drivers/ins/nmea.hpp"
#include "drivers/ins/serial_reader.hpp"
#include "config/clock.hpp"

namespace rhpos::ins {
namespace {

namespace fs = std::filesystem;

/// One pseudo-terminal; the slave path is published through `link` (replaced atomically).
struct Pty {
  int master = -1;
  std::string slave_path;
  bool open(const fs::path& link) {
    termios raw{};
    cfmakeraw(&raw);
    int slave = -1;
    char name[128] = {};
    if (openpty(&master, &slave, name, &raw, nullptr) != 0) return false;
    ::close(slave);  // the reader opens its own; the node lives while the master is open
    slave_path = name;
    const fs::path tmp = link.string() + ".new";
    fs::remove(tmp);
    fs::create_symlink(slave_path, tmp);
    fs::rename(tmp, link);
    return true;
  }
  void write_all(const std::string& bytes) const {
    size_t off = 0;
    while (off < bytes.size()) {
      const ssize_t n = ::write(master, bytes.data() + off, bytes.size() - off);
      if (n > 0) off += static_cast<size_t>(n);
      else std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  void close() {
    if (master >= 0) ::close(master);
    master = -1;
  }
};

/// Waits for a condition with a generous deadline; the deadline only bounds a hung test.
template <class F>
bool eventually(F&& f, double seconds = 10.0) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (f()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return f();
}

fusion::InsSample sample(int i) {
  fusion::InsSample s;
  s.gps_time_s = 100000 + i * 0.005;
  s.has_attitude = s.has_position = s.has_velocity = true;
  s.heading_deg = 270.0 + i * 0.01;
  s.pitch_deg = 0.5;
  s.roll_deg = -0.25;
  s.latitude_deg = 34.2641234;
  s.longitude_deg = 108.9412345;
  s.altitude_m = 412.35;
  s.mode = fusion::InsMode::kPureInertial;
  return s;
}

class SerialReaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("rhpos_ins_pty_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    link_ = dir_ / "ttyINS";
  }
  void TearDown() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    pty_.close();
    fs::remove_all(dir_);
  }
  void start(bool flip_pitch = false) {
    SerialReaderOptions o;
    o.device = link_.string();
    o.baud = 115200;
    o.reopen_min_s = 0.02;
    o.reopen_max_s = 0.2;
    o.poll_timeout_s = 0.02;
    DecoderOptions d;
    d.signs.flip_pitch = flip_pitch;
    SerialReader::Handlers h;
    h.on_nav = [this](const fusion::InsSample& s) {
      std::lock_guard<std::mutex> lock(mutex_);
      navs_.push_back(s);
    };
    reader_ = std::make_unique<SerialReader>(o, d, h);
    ASSERT_TRUE(reader_->configuration_error().empty()) << reader_->configuration_error();
    thread_ = std::thread([this] { reader_->run(stop_); });
  }
  std::vector<fusion::InsSample> navs() {
    std::lock_guard<std::mutex> lock(mutex_);
    return navs_;
  }

  fs::path dir_, link_;
  Pty pty_;
  std::atomic<bool> stop_{false};
  std::unique_ptr<SerialReader> reader_;
  std::thread thread_;
  std::mutex mutex_;
  std::vector<fusion::InsSample> navs_;
};

TEST_F(SerialReaderTest, DecodesThroughAPtyDespiteGarbageAndBadSentences) {
  ASSERT_TRUE(pty_.open(link_));
  start(true);
  ASSERT_TRUE(eventually([&] { return reader_->counters().opens == 1; }));

  const double t_before = clock::monotonic_s();
  std::string stream = "\x13\x80garbage";
  for (int i = 0; i < 50; ++i) stream += format_gpfpd(sample(i), 2345) + "\r\n";
  stream += "$GPFPD,2345,100000.250,270.5";                      // truncated by the next '$'
  stream += format_gpfpd(sample(50), 2345) + "\r\n";
  std::string bad = format_gpfpd(sample(51), 2345);
  bad[bad.size() - 1] = bad[bad.size() - 1] == 'A' ? 'B' : 'A';  // bad checksum
  stream += bad + "\r\n";
  stream += finish_sentence("GPFPD,2345,100000.300,,,,,,,,,,0.000,0,0,08") + "\r\n";  // empty fields: no fix
  stream += std::string("$GPFPD,2\0\0\0", 11) + "\r\n";          // NULs
  stream += "$GPFPD," + std::string(500, '1') + "\r\n";          // overlong
  stream += finish_sentence("GPRMC,204132.00,A") + "\r\n";       // skipped
  stream += "\xff\xfe random \x01 bytes ";
  stream += format_gpfpd(sample(52), 2345) + "\r\n";
  // Dribble it in small writes so reads see partial lines.
  for (size_t i = 0; i < stream.size(); i += 13) {
    pty_.write_all(stream.substr(i, 13));
    if (i % 260 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_TRUE(eventually([&] { return reader_->counters().sentences.total.sentences >= 58; }))
      << reader_->counters().sentences.total.sentences;
  const double t_after = clock::monotonic_s();

  const SerialReaderCounters c = reader_->counters();
  EXPECT_EQ(c.sentences.total.sentences, 58u);
  EXPECT_EQ(c.sentences.total.used, 52u);
  EXPECT_EQ(c.sentences.total.bad_checksum, 1u);
  EXPECT_EQ(c.sentences.total.no_fix, 1u);
  EXPECT_EQ(c.sentences.total.malformed, 3u);  // truncated, NULs, overlong
  EXPECT_EQ(c.sentences.total.skipped, 1u);
  EXPECT_EQ(c.sentences.find("GPFPD")->used, 52u);
  EXPECT_EQ(c.sentences.find("GPRMC")->skipped, 1u);
  EXPECT_GT(c.garbage_bytes, 10u);
  EXPECT_EQ(c.bytes, stream.size());

  const auto got = navs();
  ASSERT_EQ(got.size(), 52u);
  for (size_t i = 0; i < got.size(); ++i) {
    const int k = i < 51 ? static_cast<int>(i) : 52;
    EXPECT_NEAR(got[i].heading_deg, sample(k).heading_deg, 1e-9) << i;
    EXPECT_DOUBLE_EQ(got[i].pitch_deg, -0.5);   // flipped as configured
    EXPECT_DOUBLE_EQ(got[i].roll_deg, -0.25);
    // Host receive time on CLOCK_MONOTONIC; a stamp may precede its read by the wire time of the
    // bytes after it in that read (at most one 4 KiB read: 0.36 s at 115200 baud).
    EXPECT_GE(got[i].t_s, t_before - 4096 * 10.0 / 115200);
    EXPECT_LE(got[i].t_s, t_after);
    if (i > 0) {
      EXPECT_GT(got[i].t_s, got[i - 1].t_s);  // distinct stamps even within one read
    }
  }
}

TEST_F(SerialReaderTest, SentencesOfOneReadGetDistinctStampsSpacedByTheirWireTime) {
  ASSERT_TRUE(pty_.open(link_));
  start();
  ASSERT_TRUE(eventually([&] { return reader_->counters().opens == 1; }));
  std::string burst;
  std::vector<size_t> ends;  // offset of each sentence's last byte in the burst
  for (int i = 0; i < 30; ++i) {
    burst += format_gpfpd(sample(i), 2345) + "\r";
    ends.push_back(burst.size() - 1);
    burst += "\n";
  }
  pty_.write_all(burst);  // one write: most of it arrives in one read
  ASSERT_TRUE(eventually([&] { return navs().size() == 30; }));
  const auto got = navs();
  const double byte_s = 10.0 / 115200;
  int same_read_pairs = 0;
  for (size_t i = 1; i < got.size(); ++i) {
    const double dt = got[i].t_s - got[i - 1].t_s;
    EXPECT_GT(dt, 0) << i;
    // Within one read, consecutive stamps differ by exactly the wire time of the bytes between them.
    if (std::fabs(dt - static_cast<double>(ends[i] - ends[i - 1]) * byte_s) < 1e-9) ++same_read_pairs;
  }
  EXPECT_GT(same_read_pairs, 0);
}

TEST_F(SerialReaderTest, DeviceThatDisappearsAndComesBack) {
  ASSERT_TRUE(pty_.open(link_));
  start();
  ASSERT_TRUE(eventually([&] { return reader_->counters().opens == 1; }));
  std::string before;
  for (int i = 0; i < 10; ++i) before += format_gpfpd(sample(i), 2345) + "\r\n";
  before += "$GPFPD,2345,1000";  // a sentence cut by the unplug
  pty_.write_all(before);
  ASSERT_TRUE(eventually([&] { return navs().size() == 10 && reader_->counters().bytes == before.size(); }));

  // Unplug: the master goes away, the slave node with it; the path dangles for a while.
  pty_.close();
  ASSERT_TRUE(eventually([&] { return reader_->counters().device_lost == 1; }));
  EXPECT_FALSE(reader_->counters().connected);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // a few failed reopens

  // Plug back in: a new pty behind the same path.
  ASSERT_TRUE(pty_.open(link_));
  ASSERT_TRUE(eventually([&] { return reader_->counters().opens == 2; }));
  for (int i = 10; i < 20; ++i) pty_.write_all(format_gpfpd(sample(i), 2345) + "\r\n");
  ASSERT_TRUE(eventually([&] { return navs().size() == 20; }));

  const SerialReaderCounters c = reader_->counters();
  EXPECT_TRUE(c.connected);
  EXPECT_EQ(c.reopens, 1u);
  EXPECT_EQ(c.device_lost, 1u);
  EXPECT_EQ(c.sentences.total.used, 20u);
  EXPECT_EQ(c.sentences.total.malformed, 1u);  // the cut sentence, counted when the device went
  const auto got = navs();
  for (int i = 0; i < 20; ++i) EXPECT_NEAR(got[i].heading_deg, sample(i).heading_deg, 1e-9) << i;
}

TEST_F(SerialReaderTest, MissingDeviceIsRetriedAndCounted) {
  start();  // nothing behind the path yet
  ASSERT_TRUE(eventually([&] { return reader_->counters().open_failures >= 2; }));
  EXPECT_EQ(reader_->counters().opens, 0u);
  ASSERT_TRUE(pty_.open(link_));
  ASSERT_TRUE(eventually([&] { return reader_->counters().opens == 1; }));
  pty_.write_all(format_gpfpd(sample(1), 2345) + "\r\n");
  ASSERT_TRUE(eventually([&] { return navs().size() == 1; }));
  EXPECT_EQ(reader_->counters().reopens, 1u);
}

TEST(SerialReaderOptions, RejectsNonStandardBaudAndNonSerialDevices) {
  SerialReaderOptions o;
  o.baud = 12345;
  SerialReader r(o, {}, {});
  EXPECT_NE(r.configuration_error().find("12345"), std::string::npos) << r.configuration_error();
  std::atomic<bool> stop{false};
  r.run(stop);  // returns at once
  EXPECT_EQ(r.counters().opens, 0u);

  // A regular file is not a serial device: refused, counted, retried.
  const fs::path file = fs::temp_directory_path() / ("rhpos_ins_not_a_tty_" + std::to_string(::getpid()));
  { std::FILE* f = std::fopen(file.c_str(), "w"); ASSERT_NE(f, nullptr); std::fclose(f); }
  SerialReaderOptions p;
  p.device = file.string();
  p.reopen_min_s = p.reopen_max_s = 0.01;
  p.poll_timeout_s = 0.01;
  SerialReader q(p, {}, {});
  ASSERT_TRUE(q.configuration_error().empty());
  std::thread t([&] { q.run(stop); });
  EXPECT_TRUE(eventually([&] { return q.counters().open_failures >= 2; }));
  stop = true;
  t.join();
  EXPECT_EQ(q.counters().opens, 0u);
  fs::remove(file);
}

}  // namespace
}  // namespace rhpos::ins
