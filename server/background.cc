#include "background.h"

#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>

namespace clearance::server {

void BecomeBackgroundThread(const char* name) {
  (void)pthread_setname_np(pthread_self(), name);  // a name over 15 characters is refused, not fatal
  // On Linux the nice value belongs to the thread (PRIO_PROCESS with a thread id).
  const id_t self = static_cast<id_t>(gettid());
  const int now = getpriority(PRIO_PROCESS, self);
  // Best effort: a failure leaves the thread at the query threads' priority, which is only slower.
  (void)setpriority(PRIO_PROCESS, self, now + kBackgroundNice);
}

}  // namespace clearance::server
