// `rhpos decode` as a user runs it: exit codes, messages, CSV and JSON files (docs/cli.md).

#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

namespace {
const std::string kTool = std::string(RHPOS_BINARY_DIR) + "/tools/rhpos";
const std::string kReal = std::string(RHPOS_REAL_DATA_DIR) + "/";
const std::string kOut = std::string(RHPOS_BINARY_DIR) + "/lidar_decode_cli_";

struct ToolRun {
  int code = -1;
  std::string err;
};

ToolRun run_tool(const std::string& args) {
  const std::string err_path = kOut + "stderr.txt";
  const int status = std::system((kTool + " " + args + " >/dev/null 2>" + err_path).c_str());
  ToolRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream f(err_path);
  r.err.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  std::remove(err_path.c_str());
  return r;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}
}  // namespace

TEST(DecodeCli, Vlp16CaptureToCsvAndJson) {
  const std::string csv = kOut + "vlp16.csv", json = kOut + "vlp16.json";
  const ToolRun r = run_tool("decode " + kReal + "velodyne_vlp16.pcap --profile vlp16 --port 2368 --csv " + csv + " --json " + json);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string j = slurp(json);
  for (const char* key : {"\"data_packets\": 84", "\"skipped_packets\": 16", "\"bad_packets\": 0", "\"revolutions\": 1",
                          "\"points\": 19579", "\"first_azimuth_deg\": 250.35", "\"profile_mismatch\": false",
                          "\"first_device_time_us\": 332917037"})
    EXPECT_NE(j.find(key), std::string::npos) << key << " not in\n" << j;
  EXPECT_EQ(slurp(csv), slurp(std::string(RHPOS_TEST_DATA_DIR) + "/lidar/velodyne_vlp16.points.csv"));
  EXPECT_EQ(j, slurp(std::string(RHPOS_TEST_DATA_DIR) + "/lidar/velodyne_vlp16.summary.json"));
  std::remove(csv.c_str());
  std::remove(json.c_str());
}

TEST(DecodeCli, Hdl32OnVlp16ProfileSucceedsWithTheFinding) {
  const std::string json = kOut + "hdl32.json";
  const ToolRun r = run_tool("decode " + kReal + "velodyne_hdl32.pcap --profile vlp16 --json " + json);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string j = slurp(json);
  EXPECT_NE(j.find("\"data_packets\": 91"), std::string::npos);
  EXPECT_NE(j.find("\"profile_mismatch\": true"), std::string::npos);
  EXPECT_NE(j.find("packet interval 553 us"), std::string::npos) << j;
  EXPECT_NE(r.err.find("does not match the configured vlp16 profile"), std::string::npos) << r.err;
  std::remove(json.c_str());
}

TEST(DecodeCli, UserErrorsAndUsage) {
  EXPECT_EQ(run_tool("decode").code, 2);
  EXPECT_EQ(run_tool("decode a.pcap b.pcap").code, 2);
  ToolRun r = run_tool("decode " + kReal + "velodyne_vlp16.pcap --colour red");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--colour"), std::string::npos);
  r = run_tool("decode " + kReal + "velodyne_vlp16.pcap --profile hdl64");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("expected gu16 or vlp16"), std::string::npos) << r.err;
  r = run_tool("decode " + kReal + "velodyne_vlp16.pcap --port 70000");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("--port"), std::string::npos) << r.err;
  r = run_tool("decode " + kOut + "no-such-file.pcap");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("cannot open"), std::string::npos) << r.err;
  r = run_tool("decode " + kReal + "oxts_rst39.nmea.log");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("not a classic pcap file"), std::string::npos) << r.err;
  r = run_tool("decode " + kReal + "velodyne_vlp16.pcap --csv /nonexistent-dir/x.csv");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("cannot create"), std::string::npos) << r.err;
}

TEST(DecodeCli, TruncatedCaptureIsReportedNotFatal) {
  const std::string cut = kOut + "cut.pcap", json = kOut + "cut.json";
  {
    const std::string whole = slurp(kReal + "velodyne_vlp16.pcap");
    std::ofstream f(cut, std::ios::binary);
    f.write(whole.data(), static_cast<std::streamsize>(whole.size() / 2));
  }
  const ToolRun r = run_tool("decode " + cut + " --profile vlp16 --json " + json);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string j = slurp(json);
  EXPECT_NE(j.find("\"truncated\": 1"), std::string::npos) << j;
  EXPECT_NE(j.find("\"truncated_pcap\": 1"), std::string::npos) << j;
  EXPECT_NE(j.find("truncated pcap: frame at byte"), std::string::npos) << j;
  std::remove(cut.c_str());
  std::remove(json.c_str());
}
