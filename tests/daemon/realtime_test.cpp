#include "daemon/realtime.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <thread>

namespace rhpos::daemon {
namespace {

TEST(Realtime, NothingRequestedKeepsTheNormalScheduler) {
  std::thread([] {
    const auto out = apply_thread_realtime({0, -1}, "rt-none");
    EXPECT_FALSE(out.requested);
    EXPECT_FALSE(out.granted);
    int policy = -1;
    sched_param p{};
    pthread_getschedparam(pthread_self(), &policy, &p);
    EXPECT_EQ(policy, SCHED_OTHER);
    char name[16] = {};
    pthread_getname_np(pthread_self(), name, sizeof(name));
    EXPECT_STREQ(name, "rt-none");
  }).join();
}

TEST(Realtime, TheOutcomeMatchesWhatTheKernelApplied) {
  std::thread([] {
    const auto out = apply_thread_realtime({5, 0}, "rt-fifo");
    EXPECT_TRUE(out.requested);
    int policy = -1;
    sched_param p{};
    pthread_getschedparam(pthread_self(), &policy, &p);
    cpu_set_t set;
    CPU_ZERO(&set);
    pthread_getaffinity_np(pthread_self(), sizeof(set), &set);
    const bool fifo = policy == SCHED_FIFO && p.sched_priority == 5;
    const bool pinned = CPU_COUNT(&set) == 1 && CPU_ISSET(0, &set);
    EXPECT_EQ(out.granted, fifo && pinned) << out.detail;
    if (!fifo) {
      EXPECT_NE(out.detail.find("not granted"), std::string::npos) << out.detail;
    }
  }).join();
}

TEST(Realtime, ANonexistentCpuIsReportedNotFatal) {
  std::thread([] {
    const auto out = apply_thread_realtime({0, 1000}, "rt-cpu");
    EXPECT_TRUE(out.requested);
    EXPECT_FALSE(out.granted);
    EXPECT_NE(out.detail.find("CPU 1000 does not exist"), std::string::npos) << out.detail;
  }).join();
}

// Without privileges (an unprivileged user, RLIMIT_RTPRIO 0) SCHED_FIFO is refused; the thread
// runs on and the outcome says why. Needs root to become the unprivileged user.
TEST(Realtime, WithoutPrivilegesItRunsAndSaysRealTimeWasNotGranted) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root to drop to an unprivileged user";
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    rlimit zero{0, 0};
    setrlimit(RLIMIT_RTPRIO, &zero);
    rlimit mem{0, 0};
    setrlimit(RLIMIT_MEMLOCK, &mem);
    if (setgid(65534) != 0 || setuid(65534) != 0) _exit(3);
    const auto rt = apply_thread_realtime({10, -1}, "rt-unpriv");
    const auto lock = apply_memory_lock(true);
    int policy = -1;
    sched_param p{};
    pthread_getschedparam(pthread_self(), &policy, &p);
    // ASan's runtime replaces mlockall with a no-op that reports success (locking its shadow memory
    // would be absurd), so there only the scheduler half is checked.
#if defined(__SANITIZE_ADDRESS__)
    constexpr bool kRealMlockall = false;
#else
    constexpr bool kRealMlockall = true;
#endif
    const bool lock_refused = lock.requested && !lock.granted &&
                              lock.detail.find("mlockall not granted") != std::string::npos;
    const bool ok = rt.requested && !rt.granted && rt.detail.find("not granted") != std::string::npos &&
                    policy == SCHED_OTHER && (lock_refused || !kRealMlockall);
    _exit(ok ? 0 : 4);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

}  // namespace
}  // namespace rhpos::daemon
