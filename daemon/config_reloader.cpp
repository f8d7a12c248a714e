#include "daemon/config_reloader.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <system_error>

namespace rhpos::daemon {

struct ConfigReloader::Shared {
  int fd = -1;
  std::atomic<bool> done{false};
  config::LoadResult result;
  ~Shared() {
    if (fd >= 0) close(fd);
  }
};

ConfigReloader::ConfigReloader() : shared_(std::make_shared<Shared>()) {
  shared_->fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (shared_->fd < 0) throw std::system_error(errno, std::generic_category(), "eventfd for reloads");
}

ConfigReloader::~ConfigReloader() {
  if (!thread_.joinable()) return;
  if (shared_->done.load(std::memory_order_acquire))
    thread_.join();
  else
    thread_.detach();
}

int ConfigReloader::fd() const { return shared_->fd; }

bool ConfigReloader::start(const std::string& path, std::string& error) {
  if (busy()) {
    error = "a reload is already being read";
    return false;
  }
  shared_->done.store(false, std::memory_order_relaxed);
  try {
    // The thread inherits the main thread's blocked SIGTERM/SIGINT/SIGHUP: signals stay with the signalfd.
    thread_ = std::thread([shared = shared_, path] {
      try {
        shared->result = config::load_config_file(path);  // reports its own failures (loader.hpp)
      } catch (...) {
        shared->result.errors.assign(1, {"", 0, "a failure while reading the file", "a readable configuration"});
      }
      shared->done.store(true, std::memory_order_release);
      const uint64_t one = 1;
      [[maybe_unused]] const ssize_t n = write(shared->fd, &one, sizeof one);
    });
  } catch (const std::system_error& e) {
    error = std::string("cannot start a thread to read the file: ") + e.what();
    return false;
  }
  return true;
}

std::optional<config::LoadResult> ConfigReloader::take() {
  uint64_t count = 0;
  [[maybe_unused]] const ssize_t n = read(shared_->fd, &count, sizeof count);
  if (!thread_.joinable() || !shared_->done.load(std::memory_order_acquire)) return std::nullopt;
  thread_.join();
  return std::move(shared_->result);
}

}  // namespace rhpos::daemon
