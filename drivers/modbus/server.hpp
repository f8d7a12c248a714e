#pragma once
/// Modbus server of the published pose (libmodbus; register map in register_map.hpp, docs/modbus.md).
///
/// One thread calls run(); it owns the libmodbus contexts and the mapping and serves every TCP client
/// and the optional RTU line from one poll loop. Requests are framed here, not by modbus_receive(), so
/// a client that stays silent or stops in the middle of a frame never holds up the others: a half
/// frame is abandoned after indication_timeout_s (the client is dropped; a TCP stream cannot be
/// resynchronised), a silent client after idle_timeout_s. Every request is checked (length, function,
/// address range, value) before libmodbus builds the reply; what fails gets a Modbus exception.
/// The pose is pulled once per request, so all registers of one read come from the same pose.

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "drivers/modbus/register_map.hpp"
#include "fusion/pose.hpp"

struct _modbus;
struct _modbus_mapping_t;

namespace rhpos::modbus {

/// Fills the pose and returns true, or returns false while there is none yet. Called from run()'s
/// thread once per request; the daemon backs it with its seqlock.
using PoseSource = std::function<bool(fusion::FusedPose&)>;
/// Receives the validated commands a controller wrote, on run()'s thread; must not block.
using CommandSink = std::function<void(const Command&)>;

struct Counters {
  uint64_t requests = 0;          ///< complete requests handled (TCP and RTU)
  uint64_t exceptions = 0;        ///< requests answered with a Modbus exception
  uint64_t clients_accepted = 0;  ///< TCP connections accepted
  uint64_t clients_rejected = 0;  ///< connections closed at once because max_clients were connected
  uint64_t clients_now = 0;       ///< TCP clients connected now
  uint64_t timeouts = 0;          ///< half frames abandoned after the indication timeout
  uint64_t idle_drops = 0;        ///< clients dropped after idle_timeout_s of silence
  uint64_t malformed = 0;         ///< bytes that are no Modbus frame (bad header, bad CRC, overlong)
  uint64_t writes_accepted = 0;   ///< write requests that passed validation
  uint64_t writes_rejected = 0;   ///< write requests refused (address or value)
  uint64_t send_failures = 0;     ///< replies that could not be sent (client gone or not reading)
  uint64_t rtu_failures = 0;      ///< the serial line hung up or failed (then reopened every second)
};

class Server {
 public:
  /// `target_ids`: the surveyed ids a controller may select (0, automatic, is always allowed).
  Server(const config::Modbus& cfg, std::vector<int> target_ids, PoseSource pose, CommandSink commands);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Opens the TCP listener (port 0: an ephemeral port, see tcp_port()) and the RTU line when
  /// configured. Returns false with a message naming what failed.
  bool open(std::string& error);
  /// The bound TCP port after open().
  int tcp_port() const { return tcp_port_; }

  /// Serves until stop(); returns at most one poll period (50 ms) after it.
  void run();
  /// Safe from any thread and from a signal handler; returns at once.
  void stop();

  Counters counters() const;

 private:
  struct Client {
    int fd = -1;
    std::vector<uint8_t> buffer;
    int64_t last_activity_ns = 0;
    int64_t partial_since_ns = 0;  ///< 0: no partial frame buffered
    std::string peer;
  };

  void accept_clients(int64_t now_ns);
  bool read_client(Client& c, int64_t now_ns);       ///< false: close it
  bool process_client(Client& c);                    ///< false: close it
  void read_rtu(int64_t now_ns);
  void rtu_lost(const char* why);
  void reopen_rtu(int64_t now_ns);
  void process_rtu(int64_t now_ns);
  /// Handles one complete request; `header` is 7 (TCP MBAP) or 1 (RTU address). False: send failed.
  bool handle(_modbus* ctx, const uint8_t* req, int length, int header, int pdu_length);
  bool reply_exception(_modbus* ctx, const uint8_t* req, int code, const std::string& why);
  void refresh_mapping();
  void close_client(size_t index, const char* why);

  config::Modbus cfg_;
  std::vector<int> target_ids_;
  PoseSource pose_source_;
  CommandSink command_sink_;

  _modbus* tcp_ = nullptr;
  _modbus* rtu_ = nullptr;
  _modbus_mapping_t* mapping_ = nullptr;
  int listen_fd_ = -1;
  int rtu_fd_ = -1;
  int wake_fd_ = -1;
  int tcp_port_ = 0;
  std::vector<Client> clients_;
  std::vector<uint8_t> rtu_buffer_;
  int64_t rtu_last_byte_ns_ = 0;
  int64_t rtu_partial_since_ns_ = 0;
  int64_t rtu_gap_ns_ = 0;
  int64_t rtu_reopen_ns_ = 0;
  int64_t accept_paused_until_ns_ = 0;
  uint16_t command_count_ = 0;
  std::atomic<bool> stopping_{false};
  fusion::FusedPose pose_;

  struct AtomicCounters {
    std::atomic<uint64_t> requests{0}, exceptions{0}, clients_accepted{0}, clients_rejected{0}, clients_now{0},
        timeouts{0}, idle_drops{0}, malformed{0}, writes_accepted{0}, writes_rejected{0}, send_failures{0},
        rtu_failures{0};
  } n_;
};

/// Modbus RTU CRC-16 (polynomial 0xA001 reflected, init 0xFFFF), low byte sent first.
uint16_t crc16_modbus(const uint8_t* data, size_t length);

}  // namespace rhpos::modbus
