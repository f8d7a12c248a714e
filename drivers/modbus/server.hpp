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
///
/// Connection slots are a trust boundary: anyone on the network can open TCP connections, so
/// addresses in `readers`/`writers` (the controllers) always get a slot: when all max_clients are
/// taken, the connection of another address that has been silent longest is closed to make room.
/// No address holds more than max_clients_per_address connections (a controller over its limit
/// replaces its own oldest one: a reconnect after a cable fault leaves half-open ones behind).
/// With `writers` set only those addresses may write. Every log line a client can cause is rate
/// limited per kind (logging::RateLimit), so a flood of requests cannot flood the log.

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "config/logging.hpp"
#include "config/net_address.hpp"
#include "drivers/modbus/register_map.hpp"
#include "fusion/pose.hpp"

struct _modbus;
struct _modbus_mapping_t;

namespace rhpos::modbus {

/// Fills the pose and returns true, or returns false while there is none yet. Called from run()'s
/// thread once per request; the daemon backs it with its seqlock.
using PoseSource = std::function<bool(fusion::FusedPose&)>;
/// Fills the guidance record and returns true, or false while there is none; like PoseSource.
using GuidanceSource = std::function<bool(fusion::guidance::GuidanceOutput&)>;
/// Receives the validated commands a controller wrote, on run()'s thread; must not block.
using CommandSink = std::function<void(const Command&)>;
/// Called on run()'s thread once per loop turn (at least every poll period, 50 ms): the daemon's
/// liveness check of this server, which needs no connection slot.
using TurnHook = std::function<void()>;

struct Counters {
  uint64_t requests = 0;          ///< complete requests handled (TCP and RTU)
  uint64_t exceptions = 0;        ///< requests answered with a Modbus exception
  uint64_t clients_accepted = 0;  ///< TCP connections accepted
  uint64_t clients_rejected = 0;  ///< connections closed at once: no slot (max_clients, per address)
  uint64_t clients_evicted = 0;   ///< connections closed to give a listed address its slot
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
  /// Addresses in cfg.readers/writers must parse (config validation checks them); one that does not
  /// is left out and logged.
  Server(const config::Modbus& cfg, std::vector<int> target_ids, PoseSource pose, CommandSink commands,
         TurnHook on_turn = nullptr, double log_interval_s = 5.0);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Serves the guidance block (200..244) from `source` and takes boom readings (110..112) within
  /// `boom`'s travel. Before open(); without it the guidance block reads "none" and boom writes
  /// are refused.
  void set_guidance(GuidanceSource source, const fusion::guidance::BoomParams& boom);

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
    uint32_t ip = 0;        ///< host byte order
    bool listed = false;    ///< in readers or writers: never evicted for another
    bool may_write = true;
  };

  void accept_clients(int64_t now_ns);
  bool read_client(Client& c, int64_t now_ns);       ///< false: close it
  bool process_client(Client& c);                    ///< false: close it
  void read_rtu(int64_t now_ns);
  void rtu_lost(const char* why);
  void reopen_rtu(int64_t now_ns);
  void process_rtu(int64_t now_ns);
  /// Handles one complete request; `header` is 7 (TCP MBAP) or 1 (RTU address). False: send failed.
  bool handle(_modbus* ctx, const uint8_t* req, int length, int header, int pdu_length, bool may_write = true,
              const std::string& peer = "");
  /// The slot for a new connection from `ip`: true to take it (after closing what had to make
  /// room), false to refuse it with the reason in `why`.
  bool make_room(uint32_t ip, bool listed, int64_t now_ns, std::string& why);
  void flush_log_summaries(int64_t now_ns, bool all = false);
  bool reply_exception(_modbus* ctx, const uint8_t* req, int code, const std::string& why);
  void refresh_mapping();
  void close_client(size_t index, const char* why);

  config::Modbus cfg_;
  std::vector<int> target_ids_;
  PoseSource pose_source_;
  GuidanceSource guidance_source_;
  fusion::guidance::BoomParams boom_;
  fusion::guidance::GuidanceOutput guidance_;
  CommandSink command_sink_;
  TurnHook on_turn_;
  std::vector<config::Ipv4Network> readers_, writers_;

  /// One limiter per kind of message a peer can cause.
  struct Limits {
    explicit Limits(double interval_s)
        : accept(interval_s, logging::kPeerLogBurst), refused(interval_s, logging::kPeerLogBurst),
          evicted(interval_s, logging::kPeerLogBurst), malformed(interval_s, logging::kPeerLogBurst),
          exception(interval_s, logging::kPeerLogBurst), command(interval_s, logging::kPeerLogBurst),
          rtu_frame(interval_s, logging::kPeerLogBurst), rtu_reopen(60.0, 1),
          connect(interval_s, logging::kPeerLogBurst), drop(interval_s, logging::kPeerLogBurst) {}
    logging::RateLimit accept, refused, evicted, malformed, exception, command, rtu_frame, rtu_reopen, connect, drop;
  } limits_;
  int64_t next_flush_ns_ = 0;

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
    std::atomic<uint64_t> requests{0}, exceptions{0}, clients_accepted{0}, clients_rejected{0}, clients_evicted{0},
        clients_now{0},
        timeouts{0}, idle_drops{0}, malformed{0}, writes_accepted{0}, writes_rejected{0}, send_failures{0},
        rtu_failures{0};
  } n_;
};

/// Modbus RTU CRC-16 (polynomial 0xA001 reflected, init 0xFFFF), low byte sent first.
uint16_t crc16_modbus(const uint8_t* data, size_t length);

}  // namespace rhpos::modbus
