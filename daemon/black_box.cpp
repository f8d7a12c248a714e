#include "daemon/black_box.hpp"

#include <sys/statvfs.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <vector>

#include <spdlog/spdlog.h>

#include "config/loader.hpp"
#include "fusion/frames.hpp"
#include "drivers/ins/ins_log.hpp"
#include "fusion/localizer/publication.hpp"
#include "rhpos_version.hpp"
#include "config/clock.hpp"

namespace rhpos::daemon {

namespace fs = std::filesystem;

namespace {

constexpr double kRetryAfterErrorS = 10.0;
constexpr double kSpaceCheckPeriodS = 1.0;
constexpr uint64_t kMiB = 1024 * 1024;
constexpr const char* kFolderPrefix = "rhposd-";

/// Folders the black box made: rhposd-<index, 6 to 12 digits>-<UTC start, YYYYmmddTHHMMSSZ>.
/// Nothing else in the directory is ever deleted.
bool own_folder(const fs::path& p, uint64_t& index) {
  const std::string n = p.filename().string();
  const size_t prefix = std::strlen(kFolderPrefix);
  if (n.compare(0, prefix, kFolderPrefix) != 0) return false;
  size_t i = prefix;
  index = 0;
  while (i < n.size() && i - prefix < 12 && n[i] >= '0' && n[i] <= '9') index = index * 10 + static_cast<uint64_t>(n[i++] - '0');
  if (i - prefix < 6 || i >= n.size() || n[i] != '-') return false;
  // -YYYYmmddTHHMMSSZ
  const std::string stamp = n.substr(i + 1);
  if (stamp.size() != 16 || stamp[8] != 'T' || stamp[15] != 'Z') return false;
  for (size_t k = 0; k < 15; ++k)
    if (k != 8 && (stamp[k] < '0' || stamp[k] > '9')) return false;
  return true;
}

uint64_t bytes_of(const fs::path& folder) {
  uint64_t total = 0;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file(ec)) total += it->file_size(ec);
  return total;
}

struct OwnFolder {
  uint64_t index;
  fs::path path;
};

std::vector<OwnFolder> own_folders(const fs::path& dir) {
  std::vector<OwnFolder> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    uint64_t index = 0;
    if (it->is_directory(ec) && own_folder(it->path(), index)) out.push_back({index, it->path()});
  }
  std::sort(out.begin(), out.end(), [](const OwnFolder& a, const OwnFolder& b) { return a.index < b.index; });
  return out;
}

}  // namespace

uint64_t BlackBox::Disk::free_bytes(const fs::path& dir) const {
  struct statvfs st {};
  if (statvfs(dir.c_str(), &st) != 0) return 0;
  return static_cast<uint64_t>(st.f_bavail) * st.f_frsize;
}

BlackBox::BlackBox(const config::Config& config, std::shared_ptr<spdlog::logger> log)
    : config_(config), cfg_(config_.recording), log_(std::move(log)), dir_(config_.recording.directory),
      disk_(std::make_unique<Disk>()), datagrams_(std::make_unique<SpscQueue<Datagram, 4096>>()),
      lines_(std::make_unique<SpscQueue<Line, 1024>>()), events_(std::make_unique<SpscQueue<Event, 2048>>()) {}

BlackBox::~BlackBox() {
  if (open_) end_folder(0, false);
}

bool BlackBox::open(std::string& error) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec || !fs::is_directory(dir_)) {
    error = "recording.directory: cannot create " + dir_.string() + ": " + (ec ? ec.message() : "not a folder");
    return false;
  }
  const fs::path probe = dir_ / ".rhposd-write-test";
  std::FILE* f = std::fopen(probe.c_str(), "w");
  if (!f) {
    error = "recording.directory: cannot write in " + dir_.string() + ": " + std::strerror(errno);
    return false;
  }
  std::fclose(f);
  fs::remove(probe, ec);
  closed_bytes_ = 0;
  for (const auto& o : own_folders(dir_)) {
    closed_bytes_ += bytes_of(o.path);
    next_index_ = std::max(next_index_, o.index + 1);
  }
  bytes_total_.store(closed_bytes_);
  // The first folder now, before the data threads start: the first input is recorded too.
  begin_folder(clock::monotonic_s());
  return true;
}

void BlackBox::on_datagram(size_t unit, double t_s, std::span<const uint8_t> payload) {
  if (!accepting_.load(std::memory_order_relaxed) || unit >= config_.lidar.units.size() ||
      payload.size() > kDatagramBytes) {
    count_drop();
    return;
  }
  const uint16_t port = static_cast<uint16_t>(config_.lidar.units[unit].port);
  if (!datagrams_->try_emplace([&](Datagram& d) {
        d.t_s = t_s;
        d.port = port;
        d.size = static_cast<uint16_t>(payload.size());
        std::memcpy(d.bytes.data(), payload.data(), payload.size());
      }))
    count_drop();
}

void BlackBox::on_sentence(double t_s, std::string_view line) {
  if (!accepting_.load(std::memory_order_relaxed) || line.size() > kLineBytes) {
    count_drop();
    return;
  }
  if (!lines_->try_emplace([&](Line& l) {
        l.t_s = t_s;
        l.size = static_cast<uint16_t>(line.size());
        std::memcpy(l.text.data(), line.data(), line.size());
      }))
    count_drop();
}

void BlackBox::on_command(double t_s, const char* name, int value) {
  if (!accepting_.load(std::memory_order_relaxed) || !events_->try_emplace([&](Event& e) {
        e.kind = Event::Kind::kCommand;
        e.name = name;
        e.value = value;
        e.t_s = t_s;
      }))
    count_drop();
}

void BlackBox::on_output(double t_out_s, const fusion::FusedPose& pose) {
  if (!accepting_.load(std::memory_order_relaxed) || !events_->try_emplace([&](Event& e) {
        e.kind = Event::Kind::kOutput;
        e.t_s = t_out_s;
        e.pose = pose;
      }))
    count_drop();
}

void BlackBox::on_boom(const fusion::guidance::TimedBoomReading& r) {
  if (!accepting_.load(std::memory_order_relaxed) || !events_->try_emplace([&](Event& e) {
        e.kind = Event::Kind::kBoom;
        e.t_s = r.t_s;
        e.boom = r.reading;
        e.boom_refused = r.out_of_range;
      }))
    count_drop();
}

uint64_t BlackBox::folder_bytes_budget() const {
  // A quarter of the ring per folder: the ring always holds the current folder and the newest
  // complete ones within max_total_mib.
  return static_cast<uint64_t>(cfg_.max_total_mib * kMiB) / 4;
}

bool BlackBox::make_room(uint64_t budget) {
  const uint64_t max_total = static_cast<uint64_t>(cfg_.max_total_mib * kMiB);
  const uint64_t min_free = static_cast<uint64_t>(cfg_.min_free_mib * kMiB);
  for (const auto& o : own_folders(dir_)) {
    const bool ring_fits = closed_bytes_ + folder_bytes_ + budget <= max_total;
    const bool disk_fits = disk_->free_bytes(dir_) >= min_free + budget;
    if (ring_fits && disk_fits) return true;
    if (o.path == folder_) continue;
    const uint64_t b = bytes_of(o.path);
    std::error_code ec;
    fs::remove_all(o.path, ec);
    if (ec) {
      log_->warn("black box: cannot delete {} to make room: {}", o.path.string(), ec.message());
      continue;
    }
    closed_bytes_ -= std::min(closed_bytes_, b);
    folders_deleted_.fetch_add(1, std::memory_order_relaxed);
    log_->info("black box: deleted the oldest run folder {} ({:.1f} MiB) to keep within recording.max_total_mib "
               "and min_free_mib", o.path.filename().string(), static_cast<double>(b) / kMiB);
  }
  return closed_bytes_ + folder_bytes_ + budget <= max_total && disk_->free_bytes(dir_) >= min_free + budget;
}

bool BlackBox::begin_folder(double now_s) {
  folder_bytes_ = 0;
  folder_.clear();
  // The budget, and room for one drain's sentences, commands and outputs beyond it.
  if (!make_room(folder_bytes_budget() + kMiB)) {
    if (!paused_.exchange(true))
      log_->warn("black box: paused: the file system of {} has less than recording.min_free_mib ({:.0f} MiB) "
                 "free beside a new folder, and no run folder of its own is left to delete; inputs are not "
                 "recorded until there is room",
                 dir_.string(), cfg_.min_free_mib);
    accepting_.store(false);
    retry_at_s_ = now_s + kRetryAfterErrorS;
    return false;
  }
  if (paused_.exchange(false)) log_->info("black box: room again, recording resumes");
  folder_start_unix_s_ = clock::unix_s();
  const std::time_t wall = static_cast<std::time_t>(folder_start_unix_s_);
  std::tm utc{};
  gmtime_r(&wall, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &utc);
  char name[64];
  std::snprintf(name, sizeof name, "%s%06llu-%s", kFolderPrefix, static_cast<unsigned long long>(next_index_++), stamp);
  folder_ = dir_ / name;
  std::error_code ec;
  fs::create_directories(folder_, ec);
  std::string error;
  if (ec) {
    fail("cannot create " + folder_.string() + ": " + ec.message(), now_s);
    return false;
  }
  if (!pcap_.open((folder_ / "lidar.pcap").string(), error)) {
    fail(error, now_s);
    return false;
  }
  ins_log_ = std::fopen((folder_ / "ins.log").c_str(), "w");
  commands_ = std::fopen((folder_ / "commands.csv").c_str(), "w");
  outputs_ = std::fopen((folder_ / "outputs.csv").c_str(), "w");
  boom_ = std::fopen((folder_ / "boom.csv").c_str(), "w");
  if (!ins_log_ || !commands_ || !outputs_ || !boom_) {
    fail("cannot write in " + folder_.string() + ": " + std::strerror(errno), now_s);
    return false;
  }
  std::fputs("t,command,value\n", commands_);
  std::fputs("t,slew_deg,lift_deg,stroke_m\n", boom_);
  std::fprintf(outputs_, "%s\n", fusion::kOutputsCsvHeader);
  {
    std::ofstream c(folder_ / "config.yaml");
    c << "# The configuration of this recording (rhposd's black box)\n" << config::dump_config(config_);
    if (!c) {
      fail("cannot write " + (folder_ / "config.yaml").string(), now_s);
      return false;
    }
  }
  folder_start_s_ = now_s;
  folder_datagrams_ = folder_sentences_ = folder_commands_ = folder_outputs_ = folder_boom_ = 0;
  write_manifest(now_s, false);
  folder_bytes_ = bytes_of(folder_);
  folders_.fetch_add(1, std::memory_order_relaxed);
  {
    std::lock_guard<std::mutex> lock(text_mutex_);
    folder_name_ = folder_.string();
  }
  open_ = true;
  accepting_.store(true);
  log_->info("black box: recording into {}", folder_.string());
  return true;
}

void BlackBox::write_manifest(double now_s, bool complete) {
  std::ofstream m(folder_ / "manifest.yaml");
  char buf[64];
  m << "# What made this run (formats.md).\n"
    << "tool: rhposd black box\n"
    << "version: " << RHPOS_VERSION << "\n";
  std::snprintf(buf, sizeof buf, "%.0f", folder_start_unix_s_);
  m << "started_unix_s: " << buf << "\n";
  std::snprintf(buf, sizeof buf, "%.6f", folder_start_s_);
  m << "started_monotonic_s: " << buf << "\n";
  std::snprintf(buf, sizeof buf, "%.3f", std::max(0.0, now_s - folder_start_s_));
  m << "duration_s: " << buf << "\n"
    << "complete: " << (complete ? "true" : "false") << "\n"
    << "lidar_datagrams: " << folder_datagrams_ << "\nins_sentences: " << folder_sentences_
    << "\ncommands: " << folder_commands_ << "\noutputs: " << folder_outputs_ << "\nboom_readings: " << folder_boom_
    << "\n"
    << "files: [lidar.pcap, ins.log, commands.csv, outputs.csv, boom.csv, config.yaml, manifest.yaml]\n";
}

void BlackBox::end_folder(double now_s, bool complete) {
  open_ = false;
  bool ok = pcap_.close();
  for (std::FILE** f : {&ins_log_, &commands_, &outputs_, &boom_})
    if (*f) {
      ok = std::fclose(*f) == 0 && ok;
      *f = nullptr;
    }
  if (!folder_.empty() && fs::exists(folder_)) {
    write_manifest(now_s, complete && ok);
    closed_bytes_ += bytes_of(folder_);
  }
  folder_bytes_ = 0;
  folder_.clear();
  std::lock_guard<std::mutex> lock(text_mutex_);
  folder_name_.clear();
}

void BlackBox::fail(const std::string& why, double now_s) {
  write_errors_.fetch_add(1, std::memory_order_relaxed);
  log_->error("black box: {}; this folder ends here, recording starts again in a new one in {:.0f} s", why,
              kRetryAfterErrorS);
  {
    std::lock_guard<std::mutex> lock(text_mutex_);
    last_error_ = why;
  }
  end_folder(now_s, false);
  accepting_.store(false);
  retry_at_s_ = now_s + kRetryAfterErrorS;
}

void BlackBox::drain(double now_s) {
  if (!open_) {
    if (now_s >= retry_at_s_) begin_folder(now_s);
    if (!open_) {
      // Nothing is written meanwhile: what was queued before the folder ended goes, counted.
      uint64_t n = 0;
      while (datagrams_->peek()) datagrams_->pop(), ++n;
      while (lines_->peek()) lines_->pop(), ++n;
      while (events_->peek()) events_->pop(), ++n;
      if (n) dropped_.fetch_add(n, std::memory_order_relaxed);
      return;
    }
  }
  // A folder never outgrows its budget by more than one datagram: it ends in the middle of a
  // batch, and the rest goes into the next one.
  for (;;) {
    const bool full = write_queued(now_s);
    if (!open_) return;  // a write failed: the folder ended
    const bool too_old = !closing_ && now_s - folder_start_s_ >= cfg_.segment_s;
    bool low_space = false;
    if (!closing_ && now_s - last_space_check_s_ >= kSpaceCheckPeriodS) {
      last_space_check_s_ = now_s;
      low_space = disk_->free_bytes(dir_) < static_cast<uint64_t>(cfg_.min_free_mib * kMiB);
    }
    if (!full && !too_old && !low_space) return;
    end_folder(now_s, true);
    if (!begin_folder(now_s) || !full) return;
  }
}

bool BlackBox::write_queued(double now_s) {
  const uint64_t budget = folder_bytes_budget();
  bool ok = true, full = false;
  uint64_t wrote = 0;
  char row[512];
  // Commands and outputs first: they are small and matter most.
  while (const Event* e = events_->peek()) {
    if (e->kind == Event::Kind::kCommand) {
      const int n = std::snprintf(row, sizeof row, "%.6f,%s,%d\n", e->t_s, e->name, e->value);
      ok = std::fputs(row, commands_) >= 0 && ok;
      wrote += static_cast<uint64_t>(std::max(0, n));
      ++folder_commands_;
      commands_written_.fetch_add(1, std::memory_order_relaxed);
    } else if (e->kind == Event::Kind::kBoom) {
      // As boom.csv (docs/formats.md): what replay's guidance takes up at the same times.
      // A refused reading (outside the travel) is a row of nan: replay drops the head there too.
      const int n = e->boom_refused
                        ? std::snprintf(row, sizeof row, "%.6f,nan,nan,nan\n", e->t_s)
                        : std::snprintf(row, sizeof row, "%.6f,%.4f,%.4f,%.4f\n", e->t_s,
                                        e->boom.slew_rad * fusion::kRadToDeg, e->boom.lift_rad * fusion::kRadToDeg,
                                        e->boom.stroke_m);
      ok = std::fputs(row, boom_) >= 0 && ok;
      wrote += static_cast<uint64_t>(std::max(0, n));
      ++folder_boom_;
    } else {
      const int n = fusion::format_output_row(row, sizeof row, e->t_s, e->pose);
      ok = std::fputs(row, outputs_) >= 0 && std::fputc('\n', outputs_) != EOF && ok;
      wrote += static_cast<uint64_t>(std::max(0, n)) + 1;
      ++folder_outputs_;
      outputs_written_.fetch_add(1, std::memory_order_relaxed);
    }
    events_->pop();
  }
  while (const Line* l = lines_->peek()) {
    const std::string text = ins::format_ins_log_line(l->t_s, std::string_view(l->text.data(), l->size));
    ok = std::fputs(text.c_str(), ins_log_) >= 0 && std::fputc('\n', ins_log_) != EOF && ok;
    wrote += text.size() + 1;
    ++folder_sentences_;
    lines_->pop();
    sentences_written_.fetch_add(1, std::memory_order_relaxed);
  }
  while (const Datagram* d = datagrams_->peek()) {
    if (folder_bytes_ + wrote >= budget) {
      full = true;
      break;
    }
    ok = pcap_.write_udp(d->t_s, lidar::kRecordedSourceIp, lidar::kRecordedDestinationIp, lidar::kRecordedSourcePort,
                         d->port, d->bytes.data(), d->size) && ok;
    wrote += lidar::pcap_record_bytes(d->size);
    ++folder_datagrams_;
    datagrams_->pop();
    datagrams_written_.fetch_add(1, std::memory_order_relaxed);
  }
  folder_bytes_ += wrote;
  bytes_total_.store(closed_bytes_ + folder_bytes_, std::memory_order_relaxed);
  if (!ok) {
    fail("writing " + folder_.string() + " failed (" + std::strerror(errno) + ")", now_s);
    return false;
  }
  // Commands are rare and matter most: on disk at once.
  if (folder_commands_) std::fflush(commands_);
  return full;
}

void BlackBox::close(double now_s) {
  if (!open_) return;
  closing_ = true;  // what is queued goes into this folder (or, past its budget, the next)
  drain(now_s);
  accepting_.store(false);
  end_folder(now_s, true);
  retry_at_s_ = 1e300;
}

RecordingHealth BlackBox::counters() const {
  RecordingHealth c;
  c.enabled = true;
  c.datagrams = datagrams_written_.load(std::memory_order_relaxed);
  c.sentences = sentences_written_.load(std::memory_order_relaxed);
  c.commands = commands_written_.load(std::memory_order_relaxed);
  c.outputs = outputs_written_.load(std::memory_order_relaxed);
  c.dropped = dropped_.load(std::memory_order_relaxed);
  c.folders = folders_.load(std::memory_order_relaxed);
  c.folders_deleted = folders_deleted_.load(std::memory_order_relaxed);
  c.write_errors = write_errors_.load(std::memory_order_relaxed);
  c.bytes_total = bytes_total_.load(std::memory_order_relaxed);
  c.paused = paused_.load(std::memory_order_relaxed);
  std::lock_guard<std::mutex> lock(text_mutex_);
  c.folder = folder_name_;
  c.error = last_error_;
  return c;
}

}  // namespace rhpos::daemon
