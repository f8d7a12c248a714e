/// rhpos status: the running daemon's health, read from its status socket (daemon/status_socket.hpp).

#include <cstdio>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "daemon/status_socket.hpp"
#include "tools/rhpos/command.hpp"

namespace {

int run(const std::vector<std::string>& argv) {
  using namespace rhpos::tool;
  const Args args = Args::parse(argv, {"json"});
  if (!args.error.empty()) {
    std::fprintf(stderr, "rhpos status: %s\n", args.error.c_str());
    return kExitUsage;
  }
  if (const auto unknown = args.unknown({"json", "socket", "config"}); !unknown.empty()) {
    std::fprintf(stderr, "rhpos status: unknown option --%s\n", unknown.front().c_str());
    return kExitUsage;
  }
  if (!args.positional.empty()) {
    std::fprintf(stderr, "rhpos status: unexpected argument '%s'\n", args.positional.front().c_str());
    return kExitUsage;
  }
  // The socket: --socket, else the one of --config FILE, else the default of the configuration.
  std::string socket = rhpos::config::Config{}.status.socket_path;
  if (args.has("config")) {
    const auto loaded = rhpos::config::load_config_file(args.get("config"));
    if (!loaded.ok()) {
      std::fprintf(stderr, "rhpos status: %s", rhpos::config::format_errors(loaded.errors, args.get("config")).c_str());
      return kExitUserError;
    }
    socket = loaded.config.status.socket_path;
  }
  if (args.has("socket")) socket = args.get("socket");
  std::string reply, error;
  if (!rhpos::daemon::query_status(socket, args.has("json") ? "json" : "text", reply, error)) {
    std::fprintf(stderr, "rhpos status: %s\n", error.c_str());
    return kExitUserError;
  }
  std::printf("%s\n", reply.c_str());
  return kExitOk;
}

rhpos::tool::Registration reg({"status", "status [--json] [--socket PATH | --config FILE]",
                               "the running rhposd's health line (or JSON) from its status socket", &run});

}  // namespace
