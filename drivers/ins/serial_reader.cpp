#include "drivers/ins/serial_reader.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <optional>
#include <thread>
#include <vector>

#include "config/clock.hpp"
#include "drivers/ins/sentence.hpp"

namespace rhpos::ins {
namespace {

std::optional<speed_t> speed_constant(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 576000: return B576000;
    case 921600: return B921600;
    default: return std::nullopt;
  }
}

}  // namespace

SerialReaderOptions SerialReaderOptions::from_config(const config::Ins& ins, double log_interval_s) {
  SerialReaderOptions o;
  o.device = ins.device;
  o.baud = ins.baud;
  o.log_interval_s = log_interval_s;
  return o;
}

SerialReader::SerialReader(SerialReaderOptions options, DecoderOptions decoder, Handlers handlers)
    : options_(std::move(options)),
      handlers_(std::move(handlers)),
      decoder_(decoder),
      log_(logging::get("ins")),
      open_limit_(options_.log_interval_s),
      lost_limit_(options_.log_interval_s),
      bad_limit_(options_.log_interval_s) {
  if (const auto s = speed_constant(options_.baud)) {
    speed_ = static_cast<unsigned>(*s);
    byte_time_s_ = 10.0 / options_.baud;
  } else {
    config_error_ = "ins baud " + std::to_string(options_.baud) +
                    " is not a standard serial rate; expected 9600, 19200, 38400, 57600, 115200, 230400, 460800, "
                    "500000, 576000 or 921600";
  }
  if (options_.device.empty()) config_error_ = "ins device is empty; expected a serial device path such as /dev/ttyUSB0";
  if (!(options_.reopen_min_s > 0) || options_.reopen_max_s < options_.reopen_min_s)
    config_error_ = "reopen backoff must satisfy 0 < reopen_min_s <= reopen_max_s";
}

SerialReader::~SerialReader() { close_device(); }

bool SerialReader::open_device(std::string& error) {
  const int fd = ::open(options_.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    error = "cannot open " + options_.device + ": " + std::strerror(errno);
    return false;
  }
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) {
    error = options_.device + " is not a serial device (tcgetattr: " + std::strerror(errno) + ")";
    ::close(fd);
    return false;
  }
  cfmakeraw(&tio);
  tio.c_cflag &= ~(CSIZE | PARENB | CSTOPB | CRTSCTS);
  tio.c_cflag |= CS8 | CLOCAL | CREAD;
  tio.c_iflag &= ~(IXON | IXOFF | IXANY);
  // VMIN 1 with O_NONBLOCK: no data gives EAGAIN, a hung-up line gives 0 (n_tty semantics).
  tio.c_cc[VMIN] = 1;
  tio.c_cc[VTIME] = 0;
  cfsetispeed(&tio, static_cast<speed_t>(speed_));
  cfsetospeed(&tio, static_cast<speed_t>(speed_));
  if (tcsetattr(fd, TCSANOW, &tio) != 0) {
    error = "cannot configure " + options_.device + " (tcsetattr: " + std::strerror(errno) + ")";
    ::close(fd);
    return false;
  }
  fd_ = fd;
  return true;
}

void SerialReader::close_device() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void SerialReader::lose_device(const std::string& why) {
  close_device();
  std::vector<std::pair<std::string, Decoded>> lost_lines;
  ++counters_.device_lost;
  counters_.connected = false;
  framer_.finish([&](std::string_view line, LineFlaw flaw) {
    last_stamp_s_ = std::max(clock::monotonic_s(), last_stamp_s_ + 1e-6);
    lost_lines.emplace_back(std::string(line), decoder_.decode(line, last_stamp_s_, flaw));
  });
  publish_counters();
  if (handlers_.on_sentence)
    for (const auto& [line, d] : lost_lines) handlers_.on_sentence(d, line);
  uint64_t held = 0;
  if (lost_limit_.allow(held))
    log_->warn("{} lost ({}); reopening with backoff{}", options_.device, why,
               held ? " (" + std::to_string(held) + " more losses since the last message)" : "");
}

void SerialReader::handle_bytes(std::string_view bytes, double t_s) {
  // Decode the whole read first, hand samples out after: the stamps of a burst are set back from
  // its end by the wire time of the bytes that followed each line.
  struct Out {
    Decoded d;
    std::string line;
  };
  thread_local std::vector<Out> out;
  size_t used = 0;
  // Room for a whole read of the shortest real sentences (4096 bytes, 32 bytes a line) from the
  // start: a backlog delivered after a stall then needs no allocation on this thread. The slots are
  // reused, not cleared, so a line copied for on_sentence (the black box) reuses its buffer too.
  constexpr size_t kLinesPerRead = 128;
  if (out.size() < kLinesPerRead) {
    out.resize(kLinesPerRead);
    for (Out& o : out) o.line.reserve(kMaxSentenceBytes + 1);
  }
  counters_.bytes += bytes.size();
  framer_.feed(bytes, [&](std::string_view line, LineFlaw flaw) {
    const size_t after = bytes.size() - 1 - framer_.feed_offset();  // bytes that arrived after this line
    const double stamp = std::max(t_s - static_cast<double>(after) * byte_time_s_, last_stamp_s_ + 1e-6);
    last_stamp_s_ = stamp;
    const Decoded& d = decoder_.decode(line, stamp, flaw);
    if (used == out.size()) out.emplace_back();
    Out& o = out[used++];
    o.d = d;
    if (handlers_.on_sentence) o.line.assign(line);
  });
  counters_.garbage_bytes = framer_.garbage_bytes();
  publish_counters();
  for (size_t i = 0; i < used; ++i) {
    const Out& o = out[i];
    const Decoded& d = o.d;
    if (d.outcome == Outcome::kBadChecksum || d.outcome == Outcome::kMalformed) {
      uint64_t held = 0;
      if (bad_limit_.allow(held))
        log_->warn("{}: {} sentence skipped: {}{}", options_.device, outcome_name(d.outcome), d.error,
                   held ? " (" + std::to_string(held) + " more since the last message)" : "");
    }
    if (d.outcome == Outcome::kUsed) {
      if (d.has_nav && handlers_.on_nav) handlers_.on_nav(d.nav);
      if (d.has_imu && handlers_.on_imu) handlers_.on_imu(d.imu);
    }
    if (handlers_.on_sentence) handlers_.on_sentence(d, o.line);
  }
}

void SerialReader::wait(double seconds, const std::atomic<bool>& stop) {
  const double until = clock::monotonic_s() + seconds;
  while (!stop.load(std::memory_order_relaxed)) {
    if (handlers_.on_turn) handlers_.on_turn();
    const double left = until - clock::monotonic_s();
    if (left <= 0) return;
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(left, options_.poll_timeout_s)));
  }
}

void SerialReader::run(const std::atomic<bool>& stop) {
  if (!config_error_.empty()) {
    log_->error("{}", config_error_);
    return;
  }
  double backoff_s = options_.reopen_min_s;
  bool had_trouble = false;  // a loss or a failed open happened: the next open is a reopen
  std::vector<char> buf(4096);
  const int timeout_ms = std::max(1, static_cast<int>(std::lround(options_.poll_timeout_s * 1000)));
  while (!stop.load(std::memory_order_relaxed)) {
    if (handlers_.on_turn) handlers_.on_turn();
    if (fd_ < 0) {
      std::string error;
      if (!open_device(error)) {
        ++counters_.open_failures;
        publish_counters();
        had_trouble = true;
        uint64_t held = 0;
        if (open_limit_.allow(held))
          log_->warn("{}; retrying in {:.2f} s{}", error, backoff_s,
                     held ? " (" + std::to_string(held) + " more failures since the last message)" : "");
        wait(backoff_s, stop);
        backoff_s = std::min(backoff_s * 2, options_.reopen_max_s);
        continue;
      }
      ++counters_.opens;
      if (had_trouble) ++counters_.reopens;
      counters_.connected = true;
      publish_counters();
      log_->info("{} open at {} baud, 8N1 raw{}", options_.device, options_.baud, had_trouble ? " (reopened)" : "");
    }
    pollfd pfd{fd_, POLLIN, 0};
    const int n = ::poll(&pfd, 1, timeout_ms);
    if (n < 0) {
      if (errno == EINTR) continue;
      lose_device(std::string("poll: ") + std::strerror(errno));
      had_trouble = true;
      continue;
    }
    if (n == 0) {
      if (counters_dirty_) publish_counters();
      continue;
    }
    if (pfd.revents & POLLNVAL) {
      lose_device("descriptor invalid");
      had_trouble = true;
      continue;
    }
    // Drain what is there; a hang-up shows as read() 0 or an error once the data is gone.
    const ssize_t got = ::read(fd_, buf.data(), buf.size());
    const double t_s = clock::monotonic_s();
    if (got > 0) {
      handle_bytes(std::string_view(buf.data(), static_cast<size_t>(got)), t_s);
      backoff_s = options_.reopen_min_s;
      continue;
    }
    if (got < 0 && (errno == EAGAIN || errno == EINTR)) {
      if (pfd.revents & (POLLHUP | POLLERR)) {
        lose_device("hang-up");
        had_trouble = true;
      }
      continue;
    }
    lose_device(got == 0 ? std::string("end of file / hang-up") : std::string("read: ") + std::strerror(errno));
    had_trouble = true;
    wait(backoff_s, stop);
    backoff_s = std::min(backoff_s * 2, options_.reopen_max_s);
  }
  close_device();
  counters_.connected = false;
  std::lock_guard<std::mutex> lock(mutex_);  // the last word: wait for a reader if need be
  shared_ = counters_;
  shared_.sentences = decoder_.counters();
  counters_dirty_ = false;
}

void SerialReader::publish_counters() {
  // Copy-assigned into the same buffers every time: after the first reads it allocates nothing.
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock()) {
    counters_dirty_ = true;  // counters() is copying: the next read or poll turn publishes
    return;
  }
  shared_ = counters_;
  shared_.sentences = decoder_.counters();
  counters_dirty_ = false;
}

SerialReaderCounters SerialReader::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return shared_;
}

}  // namespace rhpos::ins
