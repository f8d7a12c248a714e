#pragma once
/// Reads and validates the configuration file for a reload (SIGHUP) on a thread of its own, so the
/// main loop keeps answering the watchdog, the status socket and signals however long the file
/// takes to read (a slow disk, a pipe, a file at the size limit). One parse at a time; the main
/// loop coalesces the SIGHUPs that arrive meanwhile.

#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "config/loader.hpp"

namespace rhpos::daemon {

class ConfigReloader {
 public:
  /// Throws std::system_error when its eventfd cannot be made (at start-up, not on a reload).
  ConfigReloader();
  /// A parse still running (a file that never ends) is left to finish on its own; the thread owns
  /// what it touches, so nothing it writes outlives its owner.
  ~ConfigReloader();
  ConfigReloader(const ConfigReloader&) = delete;
  ConfigReloader& operator=(const ConfigReloader&) = delete;

  /// Readable once a parse has ended.
  int fd() const;
  bool busy() const { return thread_.joinable(); }
  /// Starts reading `path`; false with `error` when no thread could be started or one is busy.
  bool start(const std::string& path, std::string& error);
  /// The ended parse's result, or nothing when none has ended yet.
  std::optional<config::LoadResult> take();

 private:
  struct Shared;
  std::shared_ptr<Shared> shared_;
  std::thread thread_;
};

}  // namespace rhpos::daemon
