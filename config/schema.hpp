#pragma once
/// The configuration schema, written once: describe_config() walks every field of Config with a
/// Visitor. The loader's reader validates YAML against it, the writer prints the resolved values,
/// so the documented keys, the accepted keys and the printed keys can never disagree.

#include <functional>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "config/config.hpp"

namespace rhpos::config {

struct ConfigError;

struct NumberSpec {
  double min = -std::numeric_limits<double>::max();
  double max = std::numeric_limits<double>::max();
  const char* unit = "";
  const char* doc = "";
  bool required = false;
};

struct IntegerSpec {
  long min = std::numeric_limits<long>::min();
  long max = std::numeric_limits<long>::max();
  const char* doc = "";
  bool required = false;
  const char* why = "";  ///< why the range is what it is, shown with an out-of-range value
};

struct TextSpec {
  const char* doc = "";
  bool required = false;
};

struct ListSpec {
  size_t min_count = 0, max_count = 0;
  double min = -std::numeric_limits<double>::max();
  double max = std::numeric_limits<double>::max();
  const char* unit = "";
  const char* doc = "";
  bool required = false;
};

struct ListCount {
  size_t min_count = 0;
  size_t max_count = 1000;
};

class Visitor {
 public:
  virtual ~Visitor() = default;
  virtual void number(const char* key, double& value, const NumberSpec& spec) = 0;
  virtual void integer(const char* key, long& value, const IntegerSpec& spec) = 0;
  virtual void boolean(const char* key, bool& value, const char* doc) = 0;
  virtual void text(const char* key, std::string& value, const TextSpec& spec) = 0;
  virtual void choice(const char* key, int& index, const std::vector<std::string>& names, const char* doc) = 0;
  virtual void numbers(const char* key, std::vector<double>& values, const ListSpec& spec) = 0;
  /// A list of strings (any count up to `max_count`, none when the key is absent).
  virtual void texts(const char* key, std::vector<std::string>& values, size_t max_count, const char* doc) = 0;
  virtual void map(const char* key, const std::function<void(Visitor&)>& body, bool required,
                   const char* doc) = 0;
  virtual void list(const char* key, size_t& count, const std::function<void(size_t)>& resize,
                    const std::function<void(size_t, Visitor&)>& element, const ListCount& spec,
                    const char* doc) = 0;
};

/// Walks every field of `config` (reading or writing, depending on the visitor).
void describe_config(Visitor& v, Config& config);
/// The text the configuration printer writes for a number (12 significant digits).
std::string number_text(double value);
/// The serial line an INS needs: its bytes sent 8N1 (10 bits a byte) with 15 % of the line kept
/// free. The check assumes the device sends all it can: $GPFPD + $GTIMU (215 bytes a sample, $GTIMU
/// whether or not ins.use_imu reads it) or GGA + PASHR (165 bytes). The simulator raises a run's baud
/// by the same rule, so the config.yaml it writes passes --check.
double ins_bytes_per_sample(InsProtocol protocol);
double min_ins_baud(InsProtocol protocol, double rate_hz);
double max_ins_rate_hz(InsProtocol protocol, int baud);

/// Cross-field checks after every field read cleanly (unique ports, unique ids, ...), and the
/// values that would otherwise fail only when the daemon opens them (addresses, path lengths).
void validate_config(const Config& config, std::vector<ConfigError>& errors);

/// sun_path of a unix socket holds 108 bytes with the terminating NUL.
constexpr size_t kMaxSocketPathBytes = 107;
/// The status socket is bound first as "<its folder>/<this, made unique>/s" (daemon/status_socket.cpp,
/// so it is never chmod-ed through a swapped name), and that path must fit sun_path as well.
constexpr std::string_view kStatusSocketPrivateDir = ".rhposd-XXXXXX";
/// The longer of the status socket's path and the path it is first bound at.
size_t status_socket_bind_bytes(std::string_view socket_path);

/// What a reload from `running` to `next` would change among the endpoints (listen addresses and
/// ports, the status socket, the CAN interface, the INS device or address, the LiDAR units' bind
/// addresses and ports, whether Modbus writes are enabled): one "key: old -> new" per change.
/// A reload changing any of them needs allow_reload_of_endpoints: true in the new file.
std::vector<std::string> endpoint_changes(const Config& running, const Config& next);

}  // namespace rhpos::config
