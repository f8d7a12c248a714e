#pragma once
/// Decodes a whole capture for a person checking a unit on site (`rhpos decode`) and for the
/// regression tests: every point as a CSV row, and a JSON summary of counters and findings.

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/pcap.hpp"

namespace rhpos::lidar {

struct CaptureDecodeOptions {
  config::LidarProfile profile = config::LidarProfile::kGu16;
  std::vector<int> ports;  ///< empty: every port that carries 1206-byte payloads
  double cut_angle_deg = 0;
  config::ReturnMode return_mode = config::ReturnMode::kStrongest;
  /// When set, these units (profiles, elevation tables, offsets, ports) are used instead.
  const config::Lidar* lidar = nullptr;
};

struct CaptureUnitSummary {
  std::string name;
  int port = 0;
  UnitCounters counters;
  ProfileCheck profile;
  double first_azimuth_deg = -1;
  uint32_t first_device_time_us = 0;
  uint64_t trailing_points = 0;  ///< points after the last cut (emitted as a partial revolution)
  bool quiet = false;
};

struct CaptureDecodeResult {
  bool opened = false;
  std::string error;  ///< why the capture could not be opened
  std::vector<CaptureUnitSummary> units;
  uint64_t data_packets = 0;     ///< decoded data packets, all units
  uint64_t skipped_packets = 0;  ///< position/status packets and datagrams to other ports
  uint64_t bad_packets = 0;      ///< wrong size, bad flag bytes, azimuth out of range
  uint64_t dropped_packets = 0;  ///< out-of-order and repeated
  uint64_t revolutions = 0;      ///< closed at the cut angle
  uint64_t points = 0;           ///< every point with a return, trailing partial revolutions included
  double first_azimuth_deg = -1;
  PcapReadCounters reader;
  std::string reader_error;
  std::map<uint16_t, uint64_t> unrouted_by_port;
  std::vector<std::string> findings;  ///< profile mismatches, truncation, units without data
};

/// Decodes `path`; writes one CSV row per point to `csv` when it is not null (header included).
CaptureDecodeResult decode_capture(const std::string& path, const CaptureDecodeOptions& options, std::FILE* csv);

/// unit,revolution,ring,azimuth_deg,range_m,x,y,z,reflectivity,t_s
void write_point_csv_header(std::FILE* csv);
void write_point_csv_row(std::FILE* csv, const perception::Revolution& revolution, const perception::LidarPoint& p);

/// The summary as a JSON object (data_packets, skipped_packets, bad_packets, revolutions, points,
/// first_azimuth_deg, profile_mismatch, findings, per-unit counters and profile check).
std::string capture_summary_json(const CaptureDecodeResult& result);
/// A few human lines of the same.
std::string capture_summary_text(const CaptureDecodeResult& result);

}  // namespace rhpos::lidar
