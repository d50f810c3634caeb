// Work split over kept threads (clearance/mapping/parallel.h): every item once, in the parts the
// contract names, at the caller's priority; background tasks on threads kept between calls.

#include "clearance/mapping/parallel.h"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

namespace clearance {
namespace {

int OwnNice() {
  errno = 0;
  const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
  EXPECT_EQ(errno, 0);
  return nice;
}

std::string OwnName() {
  char name[16] = {};
  pthread_getname_np(pthread_self(), name, sizeof(name));
  return name;
}

TEST(ParallelFor, CoversEveryItemOnceInContiguousParts) {
  for (size_t n : {size_t{0}, size_t{1}, size_t{7}, size_t{1000}, size_t{1001}}) {
    for (int threads : {1, 2, 3, 8}) {
      std::vector<std::atomic<int>> hits(n);
      std::mutex mutex;
      std::set<int> parts;
      ParallelFor(n, threads, [&](size_t begin, size_t end, int part) {
        ASSERT_LT(begin, end);
        for (size_t i = begin; i < end; ++i) ++hits[i];
        std::lock_guard<std::mutex> lock(mutex);
        EXPECT_TRUE(parts.insert(part).second) << "part " << part << " ran twice";
      });
      for (size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i], 1) << "item " << i << " n " << n << " threads " << threads;
      EXPECT_EQ(parts.size(), std::min<size_t>(n, static_cast<size_t>(threads))) << "n " << n;
    }
  }
}

TEST(ParallelForDynamic, CoversEveryItemOnceAndWorkersStayInRange) {
  constexpr size_t kN = 10007;
  std::vector<std::atomic<int>> hits(kN);
  std::atomic<int> bad_worker{0};
  ParallelForDynamic(kN, 3, 64, [&](size_t begin, size_t end, int worker) {
    if (worker < 0 || worker >= 3) ++bad_worker;
    EXPECT_LE(end - begin, size_t{64});
    for (size_t i = begin; i < end; ++i) ++hits[i];
  });
  EXPECT_EQ(bad_worker, 0);
  for (size_t i = 0; i < kN; ++i) ASSERT_EQ(hits[i], 1) << "item " << i;
}

TEST(ParallelFor, HelpersRunAtTheCallersPriority) {
  // A caller two nice steps down: its helpers too, not the priority of whoever started them first.
  std::thread caller([] {
    ASSERT_EQ(setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), OwnNice() + 2), 0);
    const int caller_nice = OwnNice();
    std::mutex mutex;
    std::set<int> nices;
    std::set<pid_t> threads;
    ParallelFor(4, 4, [&](size_t, size_t, int) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));  // all four at once
      std::lock_guard<std::mutex> lock(mutex);
      nices.insert(OwnNice());
      threads.insert(gettid());
    });
    EXPECT_EQ(nices, std::set<int>{caller_nice});
    EXPECT_EQ(threads.size(), 4u);
  });
  caller.join();
}

TEST(RunOnKeptThread, RunsLowerOnANamedThreadKeptBetweenCalls) {
  const int caller_nice = OwnNice();
  std::set<pid_t> threads;
  for (int call = 0; call < 20; ++call) {
    RunOnKeptThread("clr-test-kept", 3, [&] {
      EXPECT_EQ(OwnNice(), std::min(caller_nice + 3, 19));
      EXPECT_EQ(OwnName(), "clr-test-kept");
      EXPECT_NE(gettid(), getpid());
      threads.insert(gettid());
    });
  }
  // One call after another: the thread the first started serves them all.
  EXPECT_EQ(threads.size(), 1u);
}

TEST(RunOnKeptThread, ConcurrentCallsNeverWaitForEachOther) {
  // Two tasks that each wait for the other to start: they can finish only on two threads at once.
  std::atomic<int> started{0};
  auto task = [&] {
    ++started;
    while (started < 2) std::this_thread::yield();
  };
  std::thread other([&] { RunOnKeptThread("clr-test-pair", 0, task); });
  RunOnKeptThread("clr-test-pair", 0, task);
  other.join();
  EXPECT_EQ(started, 2);
}

TEST(RunOnKeptThread, ThreadsStartedByCallersAtAnotherPriorityRunAtTheirPools) {
  // The pool of nice +3 "clr-test-mixed" threads, started from here (nice n) with offset 3, then
  // used by callers already at n + 3 with offset 0: every thread of it runs at n + 3, whoever
  // started it.
  const int pool_nice = std::min(OwnNice() + 3, 19);
  RunOnKeptThread("clr-test-mixed", 3, [] {});
  std::atomic<int> started{0};
  std::mutex mutex;
  std::set<int> nices;
  auto task = [&] {
    ++started;
    while (started < 2) std::this_thread::yield();  // both at once: the second starts a thread
    std::lock_guard<std::mutex> lock(mutex);
    nices.insert(OwnNice());
  };
  auto caller = [&] {
    ASSERT_EQ(setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), pool_nice), 0);
    RunOnKeptThread("clr-test-mixed", 0, task);
  };
  std::thread a(caller), b(caller);
  a.join();
  b.join();
  EXPECT_EQ(nices, std::set<int>{pool_nice});
}

}  // namespace
}  // namespace clearance
