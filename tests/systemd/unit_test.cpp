// The unit CMake generates from systemd/rhposd.service.in with the install paths: `systemd-analyze
// verify` accepts it (with ExecStart pointing at the built rhposd, since verify checks that the binary
// exists), it carries the directives the daemon relies on, runs as the system user rhpos with three
// capabilities, and `systemd-analyze security` rates its exposure below 3.0 ("OK").

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>

#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int run(const std::string& command, std::string& output) {
  output.clear();
  FILE* p = popen((command + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) output.append(buf, n);
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

class Unit : public testing::Test {
 protected:
  void SetUp() override {
    std::string out;
    ASSERT_EQ(run("command -v systemd-analyze", out), 0) << "systemd-analyze is missing: run tools/install-deps";
    unit_ = read_file(std::string(RHPOS_BINARY_DIR) + "/systemd/rhposd.service");
    ASSERT_FALSE(unit_.empty());
    std::string local = unit_;
    const std::string installed = RHPOSD_INSTALL_PATH, daemon = std::string(RHPOS_BINARY_DIR) + "/daemon/rhposd";
    for (size_t at; (at = local.find(installed)) != std::string::npos;) local.replace(at, installed.size(), daemon);
    char tmpl[] = "/tmp/rhposd-unit-test.XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    std::ofstream(dir_ + "/rhposd.service") << local;
  }
  void TearDown() override {
    std::string out;
    if (!dir_.empty()) run("rm -rf " + dir_, out);
  }
  bool has(const std::string& line) const {
    return std::regex_search(unit_, std::regex("(^|\n)" + line + "(\n|$)"));
  }
  std::string unit_, dir_;
};

TEST_F(Unit, SystemdAnalyzeVerifyAcceptsIt) {
  std::string out;
  EXPECT_EQ(run("systemd-analyze verify " + dir_ + "/rhposd.service", out), 0) << out;
  EXPECT_EQ(out, "") << "verify printed warnings";
}

TEST_F(Unit, CarriesTheDirectivesTheDaemonReliesOn) {
  for (const char* line : {"Type=notify", "WatchdogSec=[0-9]+s", "Restart=on-failure", "ProtectSystem=strict",
                           "NoNewPrivileges=yes",
                           "CapabilityBoundingSet=CAP_NET_BIND_SERVICE CAP_SYS_NICE CAP_IPC_LOCK",
                           "AmbientCapabilities=CAP_NET_BIND_SERVICE CAP_SYS_NICE CAP_IPC_LOCK", "User=rhpos",
                           "SupplementaryGroups=dialout",
                           "RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX AF_CAN AF_NETLINK",
                           "DeviceAllow=/dev/ttyUSB0 rw", "RuntimeDirectory=rhposd", "StateDirectory=rhpos",
                           "ExecReload=/bin/kill -HUP \\$MAINPID"})
    EXPECT_TRUE(has(line)) << "missing: " << line;
  EXPECT_FALSE(has("RestrictRealtime=(yes|true|1)")) << "SCHED_FIFO threads need real-time scheduling";
  EXPECT_FALSE(has("DynamicUser=yes")) << "the package's user rhpos owns nothing that a dynamic user could not";
}

TEST_F(Unit, AllowsOnlyTheConfiguredDeviceAndBoundsMemory) {
  // The example configuration's INS device and nothing else: no class of serial devices.
  EXPECT_FALSE(std::regex_search(unit_, std::regex("(^|\n)DeviceAllow=char-"))) << unit_;
  EXPECT_TRUE(has("DevicePolicy=closed"));
  std::smatch m;
  ASSERT_TRUE(std::regex_search(unit_, m, std::regex("(^|\n)MemoryMax=([0-9]+)M(\n|$)"))) << "no MemoryMax= in M";
  // Well above the peak RSS measured at full rate (30 MB, README), so a normal run never meets it.
  EXPECT_GE(std::stoi(m[2]), 4 * 30);
}

TEST_F(Unit, TheDocumentedDropInsVerify) {
  // The drop-ins shipped under the doc folder's examples/, as a commissioning engineer installs them.
  std::string out;
  ASSERT_EQ(run("mkdir -p " + dir_ + "/rhposd.service.d", out), 0) << out;
  for (const char* name : {"rhposd-devices.conf", "rhposd-network.conf"}) {
    const std::string text = read_file(std::string(RHPOS_SOURCE_DIR) + "/systemd/" + name);
    ASSERT_FALSE(text.empty()) << name;
    std::ofstream(dir_ + "/rhposd.service.d/" + name) << text;
  }
  EXPECT_EQ(run("systemd-analyze verify " + dir_ + "/rhposd.service", out), 0) << out;
  EXPECT_EQ(out, "") << "verify printed warnings";
  const std::string devices = read_file(std::string(RHPOS_SOURCE_DIR) + "/systemd/rhposd-devices.conf");
  EXPECT_NE(devices.find("\nDeviceAllow=\nDeviceAllow=/dev/rhpos-ins rw\n"), std::string::npos)
      << "the drop-in resets the unit's list and allows the udev-named INS";
  const std::string network = read_file(std::string(RHPOS_SOURCE_DIR) + "/systemd/rhposd-network.conf");
  EXPECT_NE(network.find("\nIPAddressDeny=any\n"), std::string::npos);
  EXPECT_NE(network.find("\nIPAddressAllow=localhost\n"), std::string::npos);
}

TEST_F(Unit, NamesTheInstallPaths) {
  EXPECT_TRUE(has("ExecStart=" + std::string(RHPOSD_INSTALL_PATH) + " --config " + RHPOS_INSTALL_CONFIG))
      << unit_;
  EXPECT_EQ(unit_.find('@'), unit_.find("@system-service")) << "an unconfigured @VARIABLE@ is left";
}

TEST_F(Unit, SecurityExposureIsBelowThree) {
  std::string out;
  run("systemd-analyze security --offline=yes " + dir_ + "/rhposd.service", out);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex("Overall exposure level for rhposd.service: ([0-9.]+)"))) << out;
  const double exposure = std::stod(m[1]);
  std::printf("systemd-analyze security exposure: %.1f\n", exposure);
  EXPECT_LT(exposure, 3.0) << out;
}

}  // namespace
