#include "drivers/ins/sirius_modbus.hpp"

#include <modbus.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <thread>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "drivers/ins/serial_reader.hpp"
#include "config/clock.hpp"

namespace rhpos::ins {
namespace {

// Register offsets from kSiriusFirstRegister.
constexpr int kHeading = 31 - kSiriusFirstRegister, kRoll = 33 - kSiriusFirstRegister,
              kPitch = 35 - kSiriusFirstRegister, kAccel = 72 - kSiriusFirstRegister,
              kGyro = 78 - kSiriusFirstRegister;

uint32_t low_word_first(const SiriusRegisters& r, int i) {
  return static_cast<uint32_t>(r[i]) | (static_cast<uint32_t>(r[i + 1]) << 16);
}

void put_low_word_first(SiriusRegisters& r, int i, uint32_t v) {
  r[i] = static_cast<uint16_t>(v & 0xFFFF);
  r[i + 1] = static_cast<uint16_t>(v >> 16);
}

float as_float(uint32_t bits) {
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

uint32_t float_bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, sizeof b);
  return b;
}

bool angle(const SiriusRegisters& r, int offset, const char* name, double lo, double hi, double& out,
           std::string& error) {
  const double v = as_float(low_word_first(r, offset));
  if (!std::isfinite(v) || v < lo || v > hi) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "SIRIUS register %d-%d (%s): %g, expected a float in [%g, %g] degree",
                  kSiriusFirstRegister + offset, kSiriusFirstRegister + offset + 1, name, v, lo, hi);
    error = buf;
    return false;
  }
  out = v;
  return true;
}

}  // namespace

bool decode_sirius_registers(const SiriusRegisters& regs, const AttitudeSigns& signs, double t_s,
                             fusion::InsSample& nav, fusion::ImuSample& imu, std::string& error) {
  double heading = 0, roll = 0, pitch = 0;
  if (!angle(regs, kHeading, "heading", 0, 360, heading, error) || !angle(regs, kRoll, "roll", -180, 180, roll, error) ||
      !angle(regs, kPitch, "pitch", -90, 90, pitch, error))
    return false;
  nav = fusion::InsSample{};
  nav.t_s = t_s;
  nav.has_attitude = true;
  nav.heading_deg = heading == 360.0 ? 0.0 : heading;
  nav.roll_deg = signs.flip_roll ? -roll : roll;
  nav.pitch_deg = signs.flip_pitch ? -pitch : pitch;
  nav.mode = fusion::InsMode::kPureInertial;
  imu = fusion::ImuSample{};
  imu.t_s = t_s;
  imu.temperature_c = std::nan("");
  for (int k = 0; k < 3; ++k) {
    imu.accel_g[k] = static_cast<int32_t>(low_word_first(regs, kAccel + 2 * k)) * 1e-6;
    imu.gyro_dps[k] = static_cast<int32_t>(low_word_first(regs, kGyro + 2 * k)) * 1e-6;
  }
  return true;
}

SiriusRegisters encode_sirius_registers(const fusion::InsSample& nav, const fusion::ImuSample& imu) {
  SiriusRegisters r{};
  put_low_word_first(r, kHeading, float_bits(static_cast<float>(nav.heading_deg)));
  put_low_word_first(r, kRoll, float_bits(static_cast<float>(nav.roll_deg)));
  put_low_word_first(r, kPitch, float_bits(static_cast<float>(nav.pitch_deg)));
  for (int k = 0; k < 3; ++k) {
    put_low_word_first(r, kAccel + 2 * k, static_cast<uint32_t>(static_cast<int32_t>(std::lround(imu.accel_g[k] * 1e6))));
    put_low_word_first(r, kGyro + 2 * k, static_cast<uint32_t>(static_cast<int32_t>(std::lround(imu.gyro_dps[k] * 1e6))));
  }
  return r;
}

SiriusModbusOptions SiriusModbusOptions::from_config(const config::InsModbusTcp& m) {
  SiriusModbusOptions o;
  o.address = m.address;
  o.port = m.port;
  o.unit_id = m.unit_id;
  o.response_timeout_s = m.response_timeout_s;
  return o;
}

SiriusModbusClient::SiriusModbusClient(SiriusModbusOptions options, AttitudeSigns signs)
    : options_(std::move(options)), signs_(signs) {}

SiriusModbusClient::~SiriusModbusClient() {
  disconnect();
  if (ctx_) modbus_free(ctx_);
}

bool SiriusModbusClient::connect(std::string& error) {
  const std::string where = options_.address + ":" + std::to_string(options_.port);
  if (!ctx_) {
    ctx_ = modbus_new_tcp(options_.address.c_str(), options_.port);
    if (!ctx_) {
      error = "cannot create a Modbus TCP context for " + where + ": " + modbus_strerror(errno);
      return false;
    }
    const double t = std::max(options_.response_timeout_s, 0.001);
    const auto sec = static_cast<uint32_t>(t);
    const auto usec = static_cast<uint32_t>(std::lround((t - sec) * 1e6));
    modbus_set_response_timeout(ctx_, sec, usec);
    if (modbus_set_slave(ctx_, options_.unit_id) != 0) {
      error = "Modbus unit id " + std::to_string(options_.unit_id) + " invalid: " + modbus_strerror(errno);
      modbus_free(ctx_);
      ctx_ = nullptr;
      return false;
    }
  }
  if (modbus_connect(ctx_) != 0) {
    error = "cannot connect to the INS at " + where + ": " + modbus_strerror(errno);
    return false;
  }
  connected_ = true;
  ++counters_.connects;
  return true;
}

void SiriusModbusClient::disconnect() {
  if (ctx_ && connected_) modbus_close(ctx_);
  connected_ = false;
}

bool SiriusModbusClient::poll(fusion::InsSample& nav, fusion::ImuSample& imu, std::string& error) {
  ++counters_.polls;
  if (!connected_ && !connect(error)) {
    ++counters_.failures;
    return false;
  }
  SiriusRegisters regs{};
  const int n = modbus_read_input_registers(ctx_, kSiriusFirstRegister, kSiriusRegisterCount, regs.data());
  const double t_s = clock::monotonic_s();
  if (n != kSiriusRegisterCount) {
    error = "reading input registers " + std::to_string(kSiriusFirstRegister) + "-" +
            std::to_string(kSiriusFirstRegister + kSiriusRegisterCount - 1) + " from " + options_.address + ":" +
            std::to_string(options_.port) + " failed: " + (n < 0 ? modbus_strerror(errno) : "short reply");
    ++counters_.failures;
    disconnect();  // a fresh connection next time: after a timeout the stream may be out of step
    return false;
  }
  if (!decode_sirius_registers(regs, signs_, t_s, nav, imu, error)) {
    ++counters_.bad_values;
    return false;
  }
  ++counters_.ok;
  return true;
}

SiriusModbusReader::SiriusModbusReader(SiriusModbusOptions options, AttitudeSigns signs, double rate_hz,
                                       Handlers handlers, double log_interval_s)
    : client_(options, signs),
      period_s_(1.0 / std::clamp(rate_hz, 0.1, 1000.0)),
      handlers_(std::move(handlers)),
      log_(logging::get("ins")),
      fail_limit_(log_interval_s),
      where_(options.address + ":" + std::to_string(options.port)) {}

SiriusModbusCounters SiriusModbusReader::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return snapshot_;
}

void SiriusModbusReader::run(const std::atomic<bool>& stop) {
  constexpr double kBackoffMin_s = 0.1, kBackoffMax_s = 5.0;
  double backoff_s = kBackoffMin_s;
  double next_s = clock::monotonic_s();
  bool was_ok = false;
  while (!stop.load(std::memory_order_relaxed)) {
    if (handlers_.on_turn) handlers_.on_turn();
    fusion::InsSample nav;
    fusion::ImuSample imu;
    std::string error;
    const bool ok = client_.poll(nav, imu, error);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      snapshot_ = client_.counters();
    }
    double wait_s = period_s_;
    if (ok) {
      if (!was_ok) log_->info("INS over Modbus TCP at {}: reading", where_);
      if (handlers_.on_nav) handlers_.on_nav(nav);
      if (handlers_.on_imu) handlers_.on_imu(imu);
      backoff_s = kBackoffMin_s;
      next_s += period_s_;
      const double now = clock::monotonic_s();
      if (next_s < now) next_s = now;  // fell behind: do not try to catch up with a burst
      wait_s = next_s - now;
    } else {
      uint64_t held = 0;
      if (fail_limit_.allow(held))
        log_->warn("{}; retrying in {:.2f} s{}", error, backoff_s,
                   held ? " (" + std::to_string(held) + " more failures since the last message)" : "");
      wait_s = backoff_s;
      backoff_s = std::min(backoff_s * 2, kBackoffMax_s);
      next_s = clock::monotonic_s() + wait_s;
    }
    was_ok = ok;
    const double until = clock::monotonic_s() + wait_s;
    while (!stop.load(std::memory_order_relaxed)) {
      if (handlers_.on_turn) handlers_.on_turn();
      const double left = until - clock::monotonic_s();
      if (left <= 0) break;
      std::this_thread::sleep_for(std::chrono::duration<double>(std::min(left, 0.05)));
    }
  }
}

}  // namespace rhpos::ins
