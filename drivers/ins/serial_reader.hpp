#pragma once
/// The INS serial line: a termios reader that frames, stamps and decodes sentences, and survives
/// the serial port going away (a USB-serial adapter unplugged, a pty closed) by reopening it.
///
/// - Port: the configured device and baud (9600-921600, a standard rate), 8 data bits, no parity,
///   1 stop bit, no flow control, raw mode (no line discipline, no echo, no CR/LF mapping),
///   opened O_NOCTTY so it never becomes the daemon's controlling terminal.
/// - Reading: non-blocking, driven by poll() with a short timeout so a stop request is seen within
///   it. Each sentence is stamped with the host receive time of its last byte on CLOCK_MONOTONIC
///   (the daemon clock, frames.md "Time"): the time read() returned, minus the wire time (10 bits
///   per byte at the configured baud) of the bytes that came after it in the same read, so several
///   sentences in one read get distinct, increasing stamps. Stamps are strictly increasing (by at
///   least 1 us), which the fusion's ordering relies on.
/// - Device lost (POLLHUP/POLLERR, read() giving 0, EIO, ENXIO or ENODEV): the port is closed, the
///   pending partial line counted as malformed, and the device reopened with exponential backoff
///   (reopen_min_s doubling up to reopen_max_s; back to the minimum once data flows again). Losses,
///   failed opens and reopens are counted and logged, at most once per log interval per kind.

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <string_view>

#include "config/config.hpp"
#include "config/logging.hpp"
#include "drivers/ins/line_framer.hpp"
#include "drivers/ins/sentence_decoder.hpp"

namespace rhpos::ins {


struct SerialReaderOptions {
  std::string device = "/dev/ttyUSB0";
  int baud = 115200;
  double reopen_min_s = 0.1;    ///< first wait after the device is lost or cannot be opened
  double reopen_max_s = 5.0;    ///< the wait doubles up to this
  double poll_timeout_s = 0.1;  ///< a stop request is noticed within this
  double log_interval_s = 5.0;  ///< repeats of one warning are summarised at most this often
  static SerialReaderOptions from_config(const config::Ins& ins, double log_interval_s = 5.0);
};

struct SerialReaderCounters {
  DecoderCounters sentences;
  uint64_t bytes = 0;
  uint64_t garbage_bytes = 0;   ///< bytes outside any sentence
  uint64_t opens = 0;           ///< successful opens, the first included
  uint64_t reopens = 0;         ///< successful opens after a loss or a failed open
  uint64_t open_failures = 0;
  uint64_t device_lost = 0;
  bool connected = false;
};

class SerialReader {
 public:
  struct Handlers {
    std::function<void(const fusion::InsSample&)> on_nav;   ///< usable navigation samples
    std::function<void(const fusion::ImuSample&)> on_imu;   ///< usable raw IMU samples
    /// Every framed line with its outcome (recording, HDT headings, diagnostics); `line` as received.
    std::function<void(const Decoded&, std::string_view line)> on_sentence;
    /// Called once per poll turn (at least every poll_timeout_s, data or not): a liveness heartbeat.
    std::function<void()> on_turn;
  };

  SerialReader(SerialReaderOptions options, DecoderOptions decoder, Handlers handlers);
  ~SerialReader();
  SerialReader(const SerialReader&) = delete;
  SerialReader& operator=(const SerialReader&) = delete;

  /// Empty when the options can be used; else what is wrong (e.g. a baud rate that is not standard).
  const std::string& configuration_error() const { return config_error_; }

  /// Reads until `stop` is set (checked every poll_timeout_s). Returns at once, logging the
  /// reason, when configuration_error() is not empty. Never throws for device trouble.
  void run(const std::atomic<bool>& stop);

  /// A consistent snapshot, safe from any thread.
  SerialReaderCounters counters() const;

 private:
  bool open_device(std::string& error);
  void close_device();
  void lose_device(const std::string& why);
  void handle_bytes(std::string_view bytes, double t_s);
  void wait(double seconds, const std::atomic<bool>& stop);

  SerialReaderOptions options_;
  Handlers handlers_;
  std::string config_error_;
  unsigned speed_ = 0;  ///< termios speed constant
  double byte_time_s_ = 0;  ///< wire time of one byte, 8N1: 10 bits
  double last_stamp_s_ = -1e300;
  int fd_ = -1;

  /// Publishes counters_ and the decoder's counts for counters(). The reading thread only tries the
  /// lock, so it never waits for a status reader; what it could not publish goes out next turn.
  void publish_counters();

  SentenceDecoder decoder_;
  LineFramer framer_;
  SerialReaderCounters counters_;  ///< the reading thread's own
  bool counters_dirty_ = false;
  mutable std::mutex mutex_;       ///< guards shared_
  SerialReaderCounters shared_;

  std::shared_ptr<spdlog::logger> log_;
  logging::RateLimit open_limit_, lost_limit_, bad_limit_;
};

}  // namespace rhpos::ins
