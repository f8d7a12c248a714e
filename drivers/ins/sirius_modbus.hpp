#pragma once
/// The SIRIUS-F002SP fibre-optic INS read over Modbus TCP, for units that expose it instead of (or
/// besides) the serial sentences.
///
/// UNCONFIRMED register layout. No vendor document is public; the layout below is the one a public
/// roadheader project reads (formats.md), and it has not been checked against a unit. Verify on the
/// first installation (compare with the serial $GPFPD of the same unit) before relying on it.
/// - Modbus TCP, port 502, function 04 (read input registers), one request for addresses 30-83
///   (protocol addresses, 0-based, as sent in the PDU).
/// - 31-32 heading, 33-34 roll, 35-36 pitch: IEEE-754 float32, degree, LOW WORD FIRST (the register
///   with the lower address holds the low 16 bits; "CDAB" order). Heading clockwise from north.
///   Signs taken as $GPFPD's (pitch nose up, roll right side down); the configured flips apply.
/// - 72-77 acceleration x, y, z: int32 x 1e-6, low word first, read as g (the $GTIMU unit; the
///   source does not state the unit, which is part of what is unconfirmed).
/// - 78-83 angular rate x, y, z: int32 x 1e-6 degree/s, low word first, axes of the INS frame.
/// - No status register is known: a reading with finite, in-range angles is taken as a usable
///   pure-inertial solution (fusion::InsMode::kPureInertial).

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>

#include "config/config.hpp"
#include "config/logging.hpp"

#include "drivers/ins/sentence.hpp"
#include "fusion/ins_sample.hpp"

struct _modbus;

namespace rhpos::ins {

constexpr int kSiriusFirstRegister = 30;
constexpr int kSiriusRegisterCount = 54;  ///< addresses 30-83
using SiriusRegisters = std::array<uint16_t, kSiriusRegisterCount>;

/// Decodes the registers read from address 30 into an attitude sample and a raw IMU sample, both
/// stamped `t_s`. False with `error` naming the register and the value when an angle is not finite
/// or out of range (heading 0-360, roll -180..180, pitch -90..90).
bool decode_sirius_registers(const SiriusRegisters& regs, const AttitudeSigns& signs, double t_s,
                             fusion::InsSample& nav, fusion::ImuSample& imu, std::string& error);

/// The inverse (for simulators and tests): attitude from `nav`, rates and accelerations from `imu`.
SiriusRegisters encode_sirius_registers(const fusion::InsSample& nav, const fusion::ImuSample& imu);

struct SiriusModbusOptions {
  std::string address = "192.168.1.20";
  int port = 502;
  int unit_id = 1;
  double response_timeout_s = 0.2;
  static SiriusModbusOptions from_config(const config::InsModbusTcp& m);
};

struct SiriusModbusCounters {
  uint64_t polls = 0, ok = 0, failures = 0, bad_values = 0, connects = 0;
};

/// A polling client: poll() at the INS rate from the INS thread. One TCP connection, re-established
/// on the next poll() after any failure.
class SiriusModbusClient {
 public:
  SiriusModbusClient(SiriusModbusOptions options, AttitudeSigns signs);
  ~SiriusModbusClient();
  SiriusModbusClient(const SiriusModbusClient&) = delete;
  SiriusModbusClient& operator=(const SiriusModbusClient&) = delete;

  /// Reads and decodes one set of registers, stamped with CLOCK_MONOTONIC at the response. False
  /// with `error` (connection refused, timeout, Modbus exception, bad value) and nothing filled.
  bool poll(fusion::InsSample& nav, fusion::ImuSample& imu, std::string& error);

  const SiriusModbusCounters& counters() const { return counters_; }

 private:
  bool connect(std::string& error);
  void disconnect();

  SiriusModbusOptions options_;
  AttitudeSigns signs_;
  _modbus* ctx_ = nullptr;
  bool connected_ = false;
  SiriusModbusCounters counters_;
};

/// The INS thread's loop for transport modbus_tcp: polls at `rate_hz`, hands usable samples out,
/// and after a failure waits with backoff (0.1 s doubling to 5 s) before the next attempt. Failures
/// are counted and logged at most once per log interval.
class SiriusModbusReader {
 public:
  struct Handlers {
    std::function<void(const fusion::InsSample&)> on_nav;
    std::function<void(const fusion::ImuSample&)> on_imu;
    /// Called once per loop turn (at least every 50 ms, data or not): a liveness heartbeat.
    std::function<void()> on_turn;
  };
  SiriusModbusReader(SiriusModbusOptions options, AttitudeSigns signs, double rate_hz, Handlers handlers,
                     double log_interval_s = 5.0);

  /// Polls until `stop` is set (seen within one poll period or backoff step).
  void run(const std::atomic<bool>& stop);

  /// A consistent snapshot, safe from any thread.
  SiriusModbusCounters counters() const;

 private:
  SiriusModbusClient client_;
  double period_s_;
  Handlers handlers_;
  mutable std::mutex mutex_;
  SiriusModbusCounters snapshot_;
  std::shared_ptr<spdlog::logger> log_;
  logging::RateLimit fail_limit_;
  std::string where_;
};

}  // namespace rhpos::ins
