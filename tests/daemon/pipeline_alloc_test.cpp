// The daemon's pipeline (daemon/pipeline.hpp, the threads rhposd runs) against the simulator played
// live in a child process, with the malloc hook of malloc_hook.cpp: once the data-path threads
// (LiDAR reception, INS reader, perception, fusion) are warmed up, they make no heap allocation at all.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "config/loader.hpp"
#include "daemon/alloc_probe.hpp"
#include "daemon/heartbeat.hpp"
#include "daemon/pipeline.hpp"

namespace rhpos::daemon {
namespace {

constexpr int kRunS = 12;

TEST(PipelineAllocations, NoHeapAllocationOnTheDataPathInSteadyState) {
  auto loaded = config::load_config_file(std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml");
  ASSERT_TRUE(loaded.ok());
  config::Config cfg = loaded.config;
  const std::filesystem::path dir = testing::TempDir() + "rhpos-alloc-" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  const int base = 21000 + static_cast<int>(std::random_device{}() % 3000) * 10;
  for (size_t i = 0; i < cfg.lidar.units.size(); ++i) cfg.lidar.units[i].port = base + static_cast<int>(i);
  cfg.ins.device = (dir / "ins.pty").string();
  cfg.outputs.modbus.port = base + 5;
  cfg.outputs.can.interface.clear();
  cfg.outputs.can.pcap_path = (dir / "can.pcap").string();
  cfg.logging.level = "warn";
  // Guidance on: the ESKF thread computes it on every pose it publishes (a clothoid, an arched
  // section; no boom readings come, so the head's part stops at the stale reading).
  using namespace fusion::guidance;
  cfg.design.enabled = true;
  cfg.design.start_y_m = -40;
  cfg.design.horizontal = {{ElementKind::kLine, 44, 0, 0, 0}, {ElementKind::kClothoid, 12, 0, 0, 50},
                           {ElementKind::kArc, 30, 50, 0, 0}};
  cfg.design.vertical = {{0, -3.15, 0}, {86, -3.15, 0}};
  cfg.design.section.shape = SectionShape::kArch;
  cfg.design.section.width_m = 5;
  cfg.design.section.wall_height_m = 2.5;
  cfg.design.section.rise_m = 1.1;
  cfg.boom.enabled = true;
  cfg.boom.arm_length_m = 4.2;
  cfg.boom.slew_limit_deg = 40;
  cfg.boom.lift_min_deg = -25;
  cfg.boom.lift_max_deg = 40;
  cfg.boom.stroke_max_m = 0.6;
  const std::string config_path = (dir / "config.yaml").string();
  std::ofstream(config_path) << config::dump_config(cfg);

  const std::string rhpos = std::string(RHPOS_BINARY_DIR) + "/tools/rhpos";
  const std::string duration = std::to_string(kRunS);
  const pid_t sim = fork();
  ASSERT_GE(sim, 0);
  if (sim == 0) {
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    execl(rhpos.c_str(), rhpos.c_str(), "simulate", "s-curve", "--live", "--config", config_path.c_str(),
          "--pty-link", cfg.ins.device.c_str(), "--duration", duration.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int i = 0; i < 400 && !std::filesystem::exists(cfg.ins.device); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  ASSERT_TRUE(std::filesystem::exists(cfg.ins.device)) << "the simulator made no pseudo-terminal";

  alloc_probe::reset();
  Pipeline pipeline(cfg);
  std::string error;
  ASSERT_TRUE(pipeline.start(error)) << error;
  int status = 0;
  while (waitpid(sim, &status, WNOHANG) != sim) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const Health h = pipeline.health();
  pipeline.stop();
  std::filesystem::remove_all(dir);

#ifdef RHPOS_WITHOUT_MALLOC_HOOK
  // Sanitizer builds own the allocator, so the hook is left out: the same run then checks the
  // threads, queues and pose seqlock (what TSan watches) and that the pipeline kept up, not the counts.
  uint64_t revolutions_seen = 0;
  for (const auto& u : h.units) revolutions_seen += u.revolutions;
  EXPECT_GT(revolutions_seen, 3u * 10 * (kRunS / 3)) << "the pipeline must have run at a useful rate";
  EXPECT_GT(h.ins_samples, 100u * (kRunS / 3));
  EXPECT_GT(h.poses, 100u * (kRunS / 3));
  GTEST_SKIP() << "built without the malloc hook: allocations not counted";
#endif
  ASSERT_TRUE(alloc_probe::hook_installed());
  uint64_t revolutions = 0;
  for (const auto& u : h.units) revolutions += u.revolutions;
  const uint64_t lidar = alloc_probe::allocations(alloc_probe::kLidar);
  const uint64_t ins = alloc_probe::allocations(alloc_probe::kIns);
  const uint64_t perception = alloc_probe::allocations(alloc_probe::kPerception);
  const uint64_t fusion = alloc_probe::allocations(alloc_probe::kFusion);
  std::printf("revolutions %llu, INS samples %llu, poses %llu, fixes %llu; steady-state allocations: LiDAR "
              "thread %llu, INS thread %llu, perception thread %llu, fusion thread %llu\n",
              static_cast<unsigned long long>(revolutions), static_cast<unsigned long long>(h.ins_samples),
              static_cast<unsigned long long>(h.poses), static_cast<unsigned long long>(h.fixes),
              static_cast<unsigned long long>(lidar), static_cast<unsigned long long>(ins),
              static_cast<unsigned long long>(perception), static_cast<unsigned long long>(fusion));
  EXPECT_GT(revolutions, 3u * 10 * (kRunS / 3)) << "the pipeline must have run at a useful rate";
  EXPECT_GT(h.ins_samples, 100u * (kRunS / 3));
  EXPECT_GT(h.poses, 100u * (kRunS / 3));
  EXPECT_EQ(lidar, 0u) << "receive, decode, revolution assembly and the queue allocate nothing per packet";
  // The INS reader keeps a per-read line buffer that grows geometrically to the largest burst it
  // has seen; a per-sentence allocation would show as thousands here.
  EXPECT_LE(ins, 3u) << "allocations per INS sample: " << static_cast<double>(ins) / h.ins_samples;
  // The filter and INS histories are preallocated (fusion/history_buffer.hpp), deferred fixes reuse
  // fixed slots, perception reuses its workspace. Perception's clustering scratch may still grow a
  // few times to a new high-water mark when a larger cluster than any before appears; one
  // allocation per frame would show as hundreds here.
  EXPECT_LE(perception, 8u) << "allocations per frame: " << static_cast<double>(perception) / (revolutions / 3.0);
  EXPECT_EQ(fusion, 0u) << "the filter and INS histories are preallocated; fixes come in reserved slots";
}

}  // namespace
}  // namespace rhpos::daemon
