#pragma once
/// The daemon's typed configuration: plain structs with defaults. YAML is read at the edge
/// (config/loader.hpp); everything downstream sees only these structs.
/// Angles in degrees, lengths in metres, times in seconds, unless a name says otherwise.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "fusion/filter_params.hpp"
#include "fusion/guidance/boom.hpp"
#include "fusion/guidance/design_params.hpp"
#include "fusion/ins_plausibility_params.hpp"
#include "perception/target_params.hpp"

namespace rhpos::config {

/// Yaw, pitch, roll of eq. 2 (frames.md): gives R_S_B for a sensor S on the body.
struct RotationDeg {
  double yaw = 0, pitch = 0, roll = 0;
};

struct Extrinsics {
  std::array<double, 3> position_m = {0, 0, 0};  ///< origin of the sensor in B
  RotationDeg rotation_deg;
};

struct TunnelSurvey {
  double azimuth_deg = 0;     ///< heading of the tunnel's +Y, clockwise from north
  double grade_deg = 0;       ///< pitch of +Y, rising positive
  double cross_fall_deg = 0;  ///< roll
};

struct SurveyedTarget {
  int id = 0;
  double latitude_deg = 0, longitude_deg = 0, altitude_m = 0;  ///< WGS-84 centre of the sphere
};

struct Survey {
  TunnelSurvey tunnel;
  std::vector<SurveyedTarget> targets;  ///< the first one's centre is the tunnel origin
};

enum class LidarProfile : uint8_t { kGu16, kVlp16 };
enum class ReturnMode : uint8_t { kStrongest, kLast, kDual };

struct LidarUnit {
  std::string name;
  LidarProfile profile = LidarProfile::kGu16;
  std::string bind_address = "0.0.0.0";
  int port = 2368;
  /// The unit's own IPv4 address: datagrams from any other sender are dropped (required in a file).
  std::string source_address;
  int source_port = 0;              ///< the unit's sending UDP port when fixed; 0: any
  double cut_angle_deg = 0;         ///< a revolution ends when the azimuth passes this angle
  ReturnMode return_mode = ReturnMode::kStrongest;  ///< which returns to keep in dual mode
  Extrinsics extrinsics;
  std::vector<double> elevation_deg;  ///< empty: the formats.md table; else 16 values by laser id
  double azimuth_offset_deg = 0;
  double distance_offset_m = 0;
  double silence_timeout_s = 0.5;   ///< no packet for this long: the unit is reported quiet
};

struct Lidar {
  std::vector<LidarUnit> units;
  int receive_buffer_bytes = 8 * 1024 * 1024;
};

enum class InsProtocol : uint8_t { kGpfpd, kNmea };
enum class InsTransport : uint8_t { kSerial, kModbusTcp };

/// SIRIUS-F002SP read over Modbus TCP (unconfirmed register layout, drivers/ins/sirius_modbus.hpp).
struct InsModbusTcp {
  std::string address = "192.168.1.20";
  int port = 502;
  int unit_id = 1;
  double response_timeout_s = 0.2;
};

struct Ins {
  std::string device = "/dev/ttyUSB0";
  int baud = 460800;  ///< carries $GPFPD + $GTIMU at up to 182 Hz (min_ins_baud)
  InsProtocol protocol = InsProtocol::kGpfpd;
  Extrinsics extrinsics;          ///< position_m is the lever arm p_B(I); rotation is R_I_B misalignment
  bool flip_pitch = false;
  bool flip_roll = false;
  double expected_rate_hz = 100;
  double timeout_s = 0.5;         ///< no sample for this long: INS lost
  bool use_imu = false;           ///< read $GTIMU for the strapdown mode
  InsTransport transport = InsTransport::kSerial;  ///< modbus_tcp: poll registers at expected_rate_hz
  InsModbusTcp modbus_tcp;
  fusion::InsPlausibilityParams plausibility;  ///< samples refused before fusion (docs/faults.md, Security)
};

struct Body {
  std::array<double, 3> reference_point_m = {0, 0, 0};  ///< the published point, in B
};

enum class FloatWordOrder : uint8_t { kAbcd, kCdab };

struct ModbusRtu {
  std::string device;  ///< empty: no RTU
  int baud = 19200;
  char parity = 'N';
  int data_bits = 8;
  int stop_bits = 1;
};

struct Modbus {
  bool enabled = true;
  std::string address = "0.0.0.0";
  int port = 502;
  int unit_id = 1;
  FloatWordOrder float_word_order = FloatWordOrder::kAbcd;
  int max_clients = 32;
  int max_clients_per_address = 4;  ///< connections one IP address may hold at once
  double idle_timeout_s = 10.0;    ///< a silent client is dropped after this
  double indication_timeout_s = 0.5;  ///< a half frame is abandoned after this
  bool writes_enabled = false;     ///< the controller may select the target and request re-initialisation
  /// Addresses or CIDR networks ("10.0.0.5", "10.0.1.0/24") that always get a slot (readers and
  /// writers both); writers are also the only ones that may write, when the list is not empty.
  std::vector<std::string> readers, writers;
  ModbusRtu rtu;
};

struct Can {
  bool enabled = true;
  std::string interface = "can0";
  uint32_t base_id = 0x300;        ///< first of the frame ids, 11-bit
  double rate_hz = 50;
  bool fd = false;
  std::string pcap_path;           ///< also write every frame to this pcap (SocketCAN link type); empty: no
};

struct Outputs {
  Modbus modbus;
  Can can;
};

struct Logging {
  std::string level = "info";  ///< trace, debug, info, warn, error, critical, off
  double repeat_interval_s = 5.0;  ///< repeats of one message are summarised at most this often
};

struct ThreadRt {
  int priority = 0;  ///< SCHED_FIFO priority 1-99; 0 keeps the normal scheduler
  int cpu = -1;      ///< -1: no affinity
};

struct Realtime {
  bool mlockall = false;
  ThreadRt lidar, ins, perception, fusion, modbus, can;
};

struct Status {
  std::string socket_path = "/run/rhposd/status.sock";
  double log_period_s = 10.0;
};

/// rhposd's black box (daemon/black_box.hpp): its inputs, the controller's commands and what it
/// published, as recorded-run folders that `rhpos replay` reads, in a bounded ring on disk.
struct Recording {
  bool enabled = false;
  std::string directory = "/var/lib/rhpos/blackbox";
  double segment_s = 300;        ///< a new run folder this often
  double max_total_mib = 2048;   ///< the ring: the oldest folders go to keep all of them within this
  double min_free_mib = 512;     ///< never fill the file system below this much free space
};

struct Config {
  Survey survey;
  perception::TargetModel target;
  Lidar lidar;
  Ins ins;
  Body body;
  perception::TargetParams perception;
  fusion::FilterParams fusion;
  Outputs outputs;
  Logging logging;
  Realtime realtime;
  Status status;
  Recording recording;
  fusion::guidance::DesignParams design;
  fusion::guidance::BoomParams boom;
  /// Only a file saying so may move the daemon's endpoints on a reload (schema.hpp endpoint_changes).
  bool allow_reload_of_endpoints = false;
};

}  // namespace rhpos::config
