#pragma once
/// rhposd's black box: what the daemon received (every LiDAR datagram, every INS sentence, with
/// their receive times), what the controller commanded and what the outputs carried, written as
/// recorded-run folders (docs/formats.md) that `rhpos replay` reads: lidar.pcap, ins.log,
/// commands.csv, outputs.csv, config.yaml, manifest.yaml.
///
/// The data threads hand their inputs over through lock-free queues and never wait for the disk:
/// a full queue drops the item and counts it. One writer thread drains the queues. The folders form
/// a ring bounded twice: all of them within recording.max_total_mib (the oldest go first), and the
/// file system never below recording.min_free_mib free (recording pauses, counted, when deleting
/// its own folders cannot make room). A write error closes the folder and recording starts again in
/// a new one a while later.

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>

#include "config/config.hpp"
#include "daemon/health.hpp"
#include "daemon/spsc_queue.hpp"
#include "drivers/lidar/pcap.hpp"
#include "fusion/guidance/guide.hpp"
#include "fusion/pose.hpp"

namespace spdlog {
class logger;
}

namespace rhpos::daemon {

class BlackBox {
 public:
  /// `config` must have passed validation; the black box records with its units and writes it as
  /// each folder's config.yaml.
  BlackBox(const config::Config& config, std::shared_ptr<spdlog::logger> log);
  ~BlackBox();
  BlackBox(const BlackBox&) = delete;
  BlackBox& operator=(const BlackBox&) = delete;

  /// Creates the directory and takes stock of the folders already in it. False with `error` when it
  /// cannot be created or written.
  bool open(std::string& error);

  // Producers, one thread each: they never block and never allocate.
  /// LiDAR thread: a datagram of unit `unit` received at `t_s` (CLOCK_MONOTONIC).
  void on_datagram(size_t unit, double t_s, std::span<const uint8_t> payload);
  /// INS thread: a sentence as received (without CR LF), stamped `t_s`.
  void on_sentence(double t_s, std::string_view line);
  /// ESKF thread: a controller command as taken (commands.csv `select_target` or `reinitialise`).
  /// A command as the ESKF thread took it: its commands.csv name and value (docs/formats.md).
  void on_command(double t_s, const char* name, int value);
  /// ESKF thread: a pose as published, at `t_out_s`.
  void on_output(double t_out_s, const fusion::FusedPose& pose);
  /// ESKF thread: a boom reading as guidance took it (boom.csv, its time as received).
  void on_boom(const fusion::guidance::TimedBoomReading& reading);

  /// Writer thread: writes what is queued; begins, ends and deletes folders as the bounds say.
  /// `now_s` CLOCK_MONOTONIC.
  void drain(double now_s);
  /// Writer thread: drains and ends the current folder (its manifest says complete).
  void close(double now_s);

  /// Its counters, as the status shows them (`enabled` set; `error` the last write error).
  RecordingHealth counters() const;

  /// The free bytes of the file system holding a folder; a test puts a fuller disk in its place.
  struct Disk {
    virtual ~Disk() = default;
    virtual uint64_t free_bytes(const std::filesystem::path& dir) const;
  };
  void set_disk(std::unique_ptr<Disk> disk) { disk_ = std::move(disk); }

  /// Longest sentence and datagram kept whole; longer ones are cut (counted as dropped).
  static constexpr size_t kLineBytes = 256;
  static constexpr size_t kDatagramBytes = 1500;

 private:
  struct Datagram {
    double t_s = 0;
    uint16_t port = 0;
    uint16_t size = 0;
    std::array<uint8_t, kDatagramBytes> bytes{};
  };
  struct Line {
    double t_s = 0;
    uint16_t size = 0;
    std::array<char, kLineBytes> text{};
  };
  struct Event {
    enum class Kind : uint8_t { kCommand, kOutput, kBoom };
    Kind kind = Kind::kOutput;
    const char* name = "";  ///< a command's commands.csv name (a string literal)
    int value = 0;
    double t_s = 0;
    fusion::FusedPose pose;
    fusion::guidance::BoomReading boom;
    bool boom_refused = false;
  };

  bool begin_folder(double now_s);
  /// Writes what is queued into the current folder; true when it stopped at the folder's budget.
  bool write_queued(double now_s);
  void end_folder(double now_s, bool complete);
  void fail(const std::string& why, double now_s);
  /// Deletes the oldest folders (never the current one) until the ring fits `budget` bytes and the
  /// disk keeps its free space; false when it cannot.
  bool make_room(uint64_t budget);
  void write_manifest(double now_s, bool complete);
  uint64_t folder_bytes_budget() const;
  void count_drop() { dropped_.fetch_add(1, std::memory_order_relaxed); }

  config::Config config_;
  const config::Recording& cfg_;
  std::shared_ptr<spdlog::logger> log_;
  std::filesystem::path dir_;
  std::unique_ptr<Disk> disk_;

  std::unique_ptr<SpscQueue<Datagram, 4096>> datagrams_;  ///< about 1.7 s of three units
  std::unique_ptr<SpscQueue<Line, 1024>> lines_;
  std::unique_ptr<SpscQueue<Event, 2048>> events_;
  /// Producers queue while true, else drop (and count): off while paused or after a write error,
  /// on across the end of one folder and the start of the next, so nothing is lost between them.
  std::atomic<bool> accepting_{false};
  std::atomic<uint64_t> dropped_{0};

  // Writer thread only.
  bool open_ = false;     ///< a folder is being written
  bool closing_ = false;  ///< close(): no new folder for its age or the disk
  lidar::PcapWriter pcap_;
  std::FILE* ins_log_ = nullptr;
  std::FILE* commands_ = nullptr;
  std::FILE* outputs_ = nullptr;
  std::FILE* boom_ = nullptr;
  std::filesystem::path folder_;
  uint64_t next_index_ = 1;
  double folder_start_s_ = 0, folder_start_unix_s_ = 0;
  double retry_at_s_ = -1e300;
  double last_space_check_s_ = -1e300;
  uint64_t folder_bytes_ = 0;     ///< written into the current folder
  uint64_t closed_bytes_ = 0;     ///< the other folders of the ring
  uint64_t folder_datagrams_ = 0, folder_sentences_ = 0, folder_commands_ = 0, folder_outputs_ = 0, folder_boom_ = 0;

  // Published to counters() (any thread).
  std::atomic<uint64_t> datagrams_written_{0}, sentences_written_{0}, commands_written_{0}, outputs_written_{0};
  std::atomic<uint64_t> folders_{0}, folders_deleted_{0}, write_errors_{0}, bytes_total_{0};
  std::atomic<bool> paused_{false};
  mutable std::mutex text_mutex_;  ///< guards the two strings (writer and status threads, not the data path)
  std::string folder_name_, last_error_;
};

}  // namespace rhpos::daemon
