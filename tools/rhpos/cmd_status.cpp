/// rhpos status: the running daemon's health, read from its status socket (daemon/status_socket.hpp).

#include <cstdio>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "daemon/status_socket.hpp"
#include "tools/rhpos/command.hpp"

namespace {

rhpos::cli::Spec spec() {
  rhpos::cli::Spec s;
  s.summary = "the running rhposd's health line (or JSON) from its status socket";
  s.description =
      "Asks the running rhposd for its health over its status socket: per LiDAR unit, the INS, fusion and the "
      "outputs, as one line readable by a technician, or as JSON.";
  s.options = {
      {.name = "json", .help = "JSON instead of the text line"},
      {.name = "socket", .arg = "PATH", .help = "the status socket",
       .default_text = "status.socket_path of --config, else " + rhpos::config::Config{}.status.socket_path},
      {.name = "config", .arg = "FILE", .help = "the daemon's configuration, for its status socket"}};
  s.examples = {"rhpos status --json --config /etc/rhpos/rhposd.yaml"};
  return s;
}

int run(const rhpos::cli::Parsed& args) {
  using namespace rhpos::tool;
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

const rhpos::tool::Registration reg("status", spec(), &run);

}  // namespace
