#include "background.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <stdexcept>
#include <thread>

namespace clearance::server {
namespace {

int ThisThreadsNice() { return getpriority(PRIO_PROCESS, static_cast<id_t>(gettid())); }

// Heavy work runs kBackgroundNice below its caller, on a thread of its own: the caller (an RPC
// thread that goes on to serve queries) keeps its priority, and the threads the work starts
// inherit the lower one.
TEST(Background, RunsTheWorkLowerThanItsCallerAndLeavesTheCallerAsItWas) {
  const int caller = ThisThreadsNice();
  if (caller + kBackgroundNice > 19) GTEST_SKIP() << "this process already runs at nice " << caller;
  int inside = -100, child = -100;
  const int answer = RunInBackground([&] {
    inside = ThisThreadsNice();
    std::thread([&] { child = ThisThreadsNice(); }).join();
    return 42;
  });
  EXPECT_EQ(answer, 42);
  EXPECT_EQ(inside, caller + kBackgroundNice);
  EXPECT_EQ(child, caller + kBackgroundNice);
  EXPECT_EQ(ThisThreadsNice(), caller);
  // What the work throws reaches the caller (whose catch-all turns it into a status).
  EXPECT_THROW(RunInBackground([]() -> int { throw std::runtime_error("boom"); }), std::runtime_error);
  bool ran = false;
  RunInBackground([&] { ran = true; });
  EXPECT_TRUE(ran);
  EXPECT_EQ(ThisThreadsNice(), caller);
}

}  // namespace
}  // namespace clearance::server
