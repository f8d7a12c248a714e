// The SIRIUS-F002SP Modbus TCP client against a real Modbus TCP server (libmodbus's server API) on
// a loopback port, serving the register layout the client reads.
#include <gtest/gtest.h>
#include <modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "drivers/ins/sirius_modbus.hpp"

namespace rhpos::ins {
namespace {

/// A one-client-at-a-time Modbus TCP server with 100 input registers.
class SiriusServer {
 public:
  SiriusServer() {
    ctx_ = modbus_new_tcp("127.0.0.1", 0);
    map_ = modbus_mapping_new(0, 0, 0, 100);
    listen_ = modbus_tcp_listen(ctx_, 2);
    sockaddr_in a{};
    socklen_t len = sizeof a;
    getsockname(listen_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { serve(); });
  }
  ~SiriusServer() {
    stop_ = true;
    ::shutdown(listen_, SHUT_RDWR);
    drop_client();
    thread_.join();
    ::close(listen_);
    modbus_mapping_free(map_);
    modbus_free(ctx_);
  }
  int port() const { return port_; }
  void set(const SiriusRegisters& r) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (int i = 0; i < kSiriusRegisterCount; ++i) map_->tab_input_registers[kSiriusFirstRegister + i] = r[i];
  }
  /// The server drops the current connection (as a unit that reboots would).
  void drop_client() {
    const int s = client_.load();
    if (s >= 0) ::shutdown(s, SHUT_RDWR);
  }
  int served() const { return served_; }

 private:
  void serve() {
    uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
    while (!stop_) {
      int listening = listen_;
      const int s = modbus_tcp_accept(ctx_, &listening);  // returns the connection's socket
      if (s < 0) break;
      client_ = s;
      for (;;) {
        const int rc = modbus_receive(ctx_, query);
        if (rc == 0) continue;  // not for us
        if (rc < 0) break;      // closed
        std::lock_guard<std::mutex> lock(mutex_);
        modbus_reply(ctx_, query, rc, map_);
        ++served_;
      }
      client_ = -1;
      ::close(s);
    }
  }

  modbus_t* ctx_ = nullptr;
  modbus_mapping_t* map_ = nullptr;
  int listen_ = -1, port_ = 0;
  std::atomic<int> client_{-1};
  std::atomic<int> served_{0};
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::thread thread_;
};

fusion::InsSample attitude(double heading, double pitch, double roll) {
  fusion::InsSample s;
  s.has_attitude = true;
  s.heading_deg = heading;
  s.pitch_deg = pitch;
  s.roll_deg = roll;
  return s;
}

TEST(SiriusRegisters, LowWordFirstFloatsAndScaledIntegers) {
  fusion::ImuSample imu;
  imu.gyro_dps[0] = 0.015;
  imu.gyro_dps[1] = -0.000004;
  imu.gyro_dps[2] = 12.5;
  imu.accel_g[0] = -0.002;
  imu.accel_g[1] = 0.001;
  imu.accel_g[2] = 1.000012;
  const SiriusRegisters r = encode_sirius_registers(attitude(270.13, 0.02, 0.25), imu);
  // 270.13f = 0x438710A4: low word 0x10A4 at address 31, high word 0x4387 at 32.
  EXPECT_EQ(r[31 - kSiriusFirstRegister], 0x10A4);
  EXPECT_EQ(r[32 - kSiriusFirstRegister], 0x4387);
  // -4 (x1e-6 degree/s) as int32 low word first at 80-81.
  EXPECT_EQ(r[80 - kSiriusFirstRegister], 0xFFFC);
  EXPECT_EQ(r[81 - kSiriusFirstRegister], 0xFFFF);

  fusion::InsSample nav;
  fusion::ImuSample got;
  std::string error;
  ASSERT_TRUE(decode_sirius_registers(r, {}, 5.0, nav, got, error)) << error;
  EXPECT_NEAR(nav.heading_deg, 270.13, 1e-4);
  EXPECT_NEAR(nav.pitch_deg, 0.02, 1e-6);
  EXPECT_NEAR(nav.roll_deg, 0.25, 1e-6);
  EXPECT_EQ(nav.t_s, 5.0);
  EXPECT_TRUE(fusion::ins_mode_usable(nav.mode));
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(got.gyro_dps[k], imu.gyro_dps[k], 1e-12);
    EXPECT_NEAR(got.accel_g[k], imu.accel_g[k], 1e-12);
  }
  ASSERT_TRUE(decode_sirius_registers(r, {true, true}, 5.0, nav, got, error));
  EXPECT_NEAR(nav.pitch_deg, -0.02, 1e-6);
  EXPECT_NEAR(nav.roll_deg, -0.25, 1e-6);

  SiriusRegisters bad = encode_sirius_registers(attitude(400, 0, 0), imu);
  EXPECT_FALSE(decode_sirius_registers(bad, {}, 5.0, nav, got, error));
  EXPECT_NE(error.find("31-32"), std::string::npos) << error;
  bad = encode_sirius_registers(attitude(10, std::nan(""), 0), imu);
  EXPECT_FALSE(decode_sirius_registers(bad, {}, 5.0, nav, got, error));
  EXPECT_NE(error.find("pitch"), std::string::npos) << error;
}

TEST(SiriusModbusClient, ReadsARealServerAndReconnects) {
  SiriusServer server;
  fusion::ImuSample imu;
  imu.gyro_dps[2] = 0.5;
  imu.accel_g[2] = 1.0;
  server.set(encode_sirius_registers(attitude(123.25, -1.5, 2.75), imu));

  SiriusModbusOptions o;
  o.address = "127.0.0.1";
  o.port = server.port();
  o.response_timeout_s = 1.0;
  SiriusModbusClient client(o, {});
  fusion::InsSample nav;
  fusion::ImuSample got;
  std::string error;
  ASSERT_TRUE(client.poll(nav, got, error)) << error;
  EXPECT_FLOAT_EQ(static_cast<float>(nav.heading_deg), 123.25f);
  EXPECT_FLOAT_EQ(static_cast<float>(nav.pitch_deg), -1.5f);
  EXPECT_FLOAT_EQ(static_cast<float>(nav.roll_deg), 2.75f);
  EXPECT_NEAR(got.gyro_dps[2], 0.5, 1e-9);
  EXPECT_NEAR(got.accel_g[2], 1.0, 1e-9);
  EXPECT_GT(nav.t_s, 0);

  // New values on the next poll, same connection.
  server.set(encode_sirius_registers(attitude(124.0, -1.0, 2.0), imu));
  ASSERT_TRUE(client.poll(nav, got, error)) << error;
  EXPECT_FLOAT_EQ(static_cast<float>(nav.heading_deg), 124.0f);
  EXPECT_EQ(client.counters().connects, 1u);

  // A value out of range is refused and counted, the connection kept.
  server.set(encode_sirius_registers(attitude(10, 95, 0), imu));
  EXPECT_FALSE(client.poll(nav, got, error));
  EXPECT_NE(error.find("pitch"), std::string::npos) << error;
  EXPECT_EQ(client.counters().bad_values, 1u);

  // The unit drops the connection: one failed poll, then a fresh connection.
  server.set(encode_sirius_registers(attitude(200, 0, 0), imu));
  server.drop_client();
  bool ok = client.poll(nav, got, error);
  if (!ok) ok = client.poll(nav, got, error);
  ASSERT_TRUE(ok) << error;
  EXPECT_FLOAT_EQ(static_cast<float>(nav.heading_deg), 200.0f);
  EXPECT_EQ(client.counters().connects, 2u);
  EXPECT_EQ(client.counters().ok, 3u);
}

TEST(SiriusModbusReader, PollsAtTheConfiguredRateFromConfiguration) {
  SiriusServer server;
  server.set(encode_sirius_registers(attitude(45.5, 1.0, -2.0), fusion::ImuSample{}));
  config::Ins cfg;
  cfg.transport = config::InsTransport::kModbusTcp;
  cfg.modbus_tcp.address = "127.0.0.1";
  cfg.modbus_tcp.port = server.port();
  cfg.flip_pitch = true;
  std::mutex m;
  std::vector<fusion::InsSample> navs;
  int imus = 0;
  SiriusModbusReader::Handlers h;
  h.on_nav = [&](const fusion::InsSample& s) {
    std::lock_guard<std::mutex> lock(m);
    navs.push_back(s);
  };
  h.on_imu = [&](const fusion::ImuSample&) {
    std::lock_guard<std::mutex> lock(m);
    ++imus;
  };
  std::atomic<int> turns{0};
  h.on_turn = [&] { ++turns; };
  SiriusModbusReader reader(SiriusModbusOptions::from_config(cfg.modbus_tcp), {cfg.flip_pitch, cfg.flip_roll}, 200.0, h);
  std::atomic<bool> stop{false};
  std::thread t([&] { reader.run(stop); });
  for (int i = 0; i < 2000; ++i) {
    {
      std::lock_guard<std::mutex> lock(m);
      if (navs.size() >= 5) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  stop = true;
  t.join();
  std::lock_guard<std::mutex> lock(m);
  ASSERT_GE(navs.size(), 5u);
  EXPECT_EQ(imus, static_cast<int>(navs.size()));
  for (size_t i = 0; i < navs.size(); ++i) {
    EXPECT_FLOAT_EQ(static_cast<float>(navs[i].heading_deg), 45.5f);
    EXPECT_FLOAT_EQ(static_cast<float>(navs[i].pitch_deg), -1.0f);  // flipped as configured
    if (i > 0) {
      EXPECT_GT(navs[i].t_s, navs[i - 1].t_s);
    }
  }
  EXPECT_EQ(reader.counters().ok, navs.size());
  EXPECT_EQ(reader.counters().connects, 1u);
  EXPECT_GE(turns.load(), static_cast<int>(navs.size()));
}

TEST(SiriusModbusClient, NothingListeningIsAClearError) {
  // Bind then close a socket to get a loopback port nobody listens on.
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t len = sizeof a;
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(s);
  SiriusModbusOptions o;
  o.address = "127.0.0.1";
  o.port = ntohs(a.sin_port);
  SiriusModbusClient client(o, {});
  fusion::InsSample nav;
  fusion::ImuSample imu;
  std::string error;
  EXPECT_FALSE(client.poll(nav, imu, error));
  EXPECT_NE(error.find("127.0.0.1:" + std::to_string(o.port)), std::string::npos) << error;
  EXPECT_EQ(client.counters().failures, 1u);
}

}  // namespace
}  // namespace rhpos::ins
