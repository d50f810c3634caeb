#include "background.h"

#include <sys/resource.h>
#include <unistd.h>

namespace clearance::server {

void LowerThisThreadsPriority() {
  // On Linux the nice value belongs to the thread (PRIO_PROCESS with a thread id).
  const id_t self = static_cast<id_t>(gettid());
  const int now = getpriority(PRIO_PROCESS, self);
  // Best effort: a failure leaves the thread at the query threads' priority, which is only slower.
  (void)setpriority(PRIO_PROCESS, self, now + kBackgroundNice);
}

}  // namespace clearance::server
