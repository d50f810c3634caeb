#include "clearance/mapping/parallel.h"

#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace clearance {
namespace {

constexpr auto kIdleEnd = std::chrono::seconds(10);  // a kept thread idle this long ends

// Tasks handed to kept threads and a count of those not yet finished, on the caller's stack.
class Latch {
 public:
  explicit Latch(size_t count) : count_(count) {}
  void CountDown() {
    // Notified under the lock: the waiter, once it sees zero, destroys the latch.
    std::lock_guard<std::mutex> lock(mutex_);
    if (--count_ == 0) zero_.notify_one();
  }
  void Wait() {
    std::unique_lock<std::mutex> lock(mutex_);
    zero_.wait(lock, [&] { return count_ == 0; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable zero_;
  size_t count_;
};

struct Job {
  std::function<void()> task;
  Latch* latch;
};

// Threads of one priority and name waiting on one queue. A job finds a waiting thread or starts
// one (which inherits the starter's priority, then lowers its own to `nice`), so that jobs run at
// once, never behind each other.
class KeptThreads {
 public:
  KeptThreads(int nice, std::string name) : nice_(nice), name_(std::move(name)) {}
  int nice() const { return nice_; }
  const std::string& name() const { return name_; }

  void Post(Job job) {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.push_back(std::move(job));
    if (queue_.size() > idle_) {
      std::thread([this] { Work(); }).detach();
    } else {
      work_.notify_one();
    }
  }

 private:
  void Work() {
    if (!name_.empty()) (void)pthread_setname_np(pthread_self(), name_.c_str());
    // On Linux the nice value belongs to the thread. Best effort: a thread cannot raise its own
    // priority, so one started by a lower-priority thread stays there (the pools' starters are
    // at or above their pool's priority).
    const id_t self = static_cast<id_t>(gettid());
    errno = 0;
    const int now = getpriority(PRIO_PROCESS, self);
    if (errno == 0 && now != nice_) (void)setpriority(PRIO_PROCESS, self, nice_);
    std::unique_lock<std::mutex> lock(mutex_);
    ++idle_;
    for (;;) {
      const bool got = work_.wait_for(lock, kIdleEnd, [&] { return !queue_.empty(); });
      --idle_;
      if (!got) return;
      Job job = std::move(queue_.front());
      queue_.pop_front();
      lock.unlock();
      job.task();
      job.task = nullptr;  // what the task holds is released before the caller goes on
      // Idle again before the caller learns the job is done: its next job finds this thread.
      lock.lock();
      ++idle_;
      lock.unlock();
      job.latch->CountDown();
      lock.lock();
    }
  }

  const int nice_;
  const std::string name_;
  std::mutex mutex_;
  std::condition_variable work_;
  std::deque<Job> queue_;
  size_t idle_{0};  // threads waiting on work_
};

int CallerNice() {
  errno = 0;
  const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
  return errno == 0 ? nice : 0;
}

// The kept threads for a caller at `caller_nice` asking for threads nice_offset lower, named
// `name`. Never destroyed: detached threads may still wait on them while the process exits.
KeptThreads& ThreadsFor(int caller_nice, int nice_offset, const char* name) {
  static std::mutex mutex;
  static std::vector<KeptThreads*>* const all = new std::vector<KeptThreads*>;
  const int nice = caller_nice + nice_offset;
  std::lock_guard<std::mutex> lock(mutex);
  for (KeptThreads* t : *all) {
    if (t->nice() == nice && t->name() == name) return *t;
  }
  all->push_back(new KeptThreads(nice, name));
  return *all->back();
}

// Runs part(w) for w in [1, parts) on kept threads at the caller's priority and part(0) here.
void RunParts(size_t parts, const std::function<void(size_t)>& part) {
  if (parts <= 1) {
    if (parts == 1) part(0);
    return;
  }
  // Helpers keep the name their first starter gave them: one name for all, so that `top -H`
  // does not show a mapping helper under a query thread's name.
  KeptThreads& threads = ThreadsFor(CallerNice(), 0, "clr-helper");
  Latch latch(parts - 1);
  for (size_t w = 1; w < parts; ++w) threads.Post(Job{[&part, w] { part(w); }, &latch});
  part(0);
  latch.Wait();
}

}  // namespace

void ParallelFor(size_t n, int threads, const std::function<void(size_t, size_t, int)>& f) {
  const size_t workers = std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(std::max(threads, 1)), n));
  if (n == 0) return;
  const size_t chunk = (n + workers - 1) / workers;
  const size_t parts = (n + chunk - 1) / chunk;
  RunParts(parts, [&](size_t w) { f(w * chunk, std::min(n, (w + 1) * chunk), static_cast<int>(w)); });
}

void ParallelForDynamic(size_t n, int threads, size_t grain, const std::function<void(size_t, size_t, int)>& f) {
  grain = std::max<size_t>(1, grain);
  const size_t chunks = (n + grain - 1) / grain;
  const size_t workers = std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(std::max(threads, 1)), chunks));
  if (n == 0) return;
  std::atomic<size_t> next{0};
  RunParts(workers, [&](size_t w) {
    for (size_t c = next.fetch_add(1, std::memory_order_relaxed); c < chunks;
         c = next.fetch_add(1, std::memory_order_relaxed)) {
      f(c * grain, std::min(n, (c + 1) * grain), static_cast<int>(w));
    }
  });
}

void RunOnKeptThread(const char* name, int nice_offset, const std::function<void()>& task) {
  Latch latch(1);
  ThreadsFor(CallerNice(), std::max(nice_offset, 0), name).Post(Job{task, &latch});
  latch.Wait();
}

}  // namespace clearance
