#include "clearance/mapping/sphere_check.h"

#include <algorithm>
#include <atomic>

#include "clearance/mapping/parallel.h"

namespace clearance {

SphereCheck CheckSphere(const DistanceField& field, const Sphere& sphere, float margin_m, UnknownPolicy unknown,
                        Interpolation interpolation) {
  const DistanceSample s = field.Sample(sphere.head<3>(), interpolation);
  SphereCheck c;
  c.state = s.state;
  c.clearance_m = s.distance_m - sphere.w();
  c.gradient_W = s.gradient_W;
  // Unknown space is free only on request, and even then not where a known obstacle is near.
  c.free = SphereClear(s, sphere.w(), margin_m, unknown);
  return c;
}

namespace {

enum class Read { kGradients, kDistances, kAboveThresholds };

template <Read kRead>
void CheckSpheresImpl(const DistanceField& field, Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                      Interpolation interpolation, Span<SphereCheck> out, Span<const float> enough_m = {}) {
  const size_t n = std::min(spheres.size(), out.size());
  // Chunks through the field's batch call: one virtual call per 64 spheres, scratch on the stack.
  constexpr size_t kChunk = 64;
  Vec3f centres[kChunk];
  float thresholds[kChunk];
  DistanceSample samples[kChunk];
  for (size_t begin = 0; begin < n; begin += kChunk) {
    const size_t m = std::min(kChunk, n - begin);
    for (size_t k = 0; k < m; ++k) centres[k] = spheres[begin + k].head<3>();
    if constexpr (kRead == Read::kGradients) {
      field.SampleBatch(Span<const Vec3f>(centres, m), interpolation, Span<DistanceSample>(samples, m));
    } else if constexpr (kRead == Read::kDistances) {
      field.SampleDistances(Span<const Vec3f>(centres, m), interpolation, Span<DistanceSample>(samples, m));
    } else {
      // Free needs distance − radius > margin; the caller needs nothing above `enough`.
      if (enough_m.size() >= n) {
        for (size_t k = 0; k < m; ++k) thresholds[k] = std::max(margin_m, enough_m[begin + k]) + spheres[begin + k].w();
      } else {
        for (size_t k = 0; k < m; ++k) thresholds[k] = margin_m + spheres[begin + k].w();
      }
      field.SampleDistancesAbove(Span<const Vec3f>(centres, m), Span<const float>(thresholds, m), interpolation,
                                 Span<DistanceSample>(samples, m));
    }
    for (size_t k = 0; k < m; ++k) {
      const DistanceSample& s = samples[k];
      SphereCheck& c = out[begin + k];
      c.state = s.state;
      c.clearance_m = s.distance_m - spheres[begin + k].w();
      if constexpr (kRead == Read::kGradients) c.gradient_W = s.gradient_W;
      c.free = SphereClear(s, spheres[begin + k].w(), margin_m, unknown);
    }
  }
}

}  // namespace

void CheckSpheres(const DistanceField& field, Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                  Interpolation interpolation, Span<SphereCheck> out, bool gradients) {
  if (gradients) {
    CheckSpheresImpl<Read::kGradients>(field, spheres, margin_m, unknown, interpolation, out);
  } else {
    CheckSpheresImpl<Read::kDistances>(field, spheres, margin_m, unknown, interpolation, out);
  }
}

void CheckSpheresFree(const DistanceField& field, Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                      Interpolation interpolation, Span<SphereCheck> out, Span<const float> enough_m) {
  CheckSpheresImpl<Read::kAboveThresholds>(field, spheres, margin_m, unknown, interpolation, out, enough_m);
}

namespace {

// read(begin, count, answers) for [0, n) in chunks of kChunk answers on the stack, split over
// threads; emit as SampleBatchInChunks says.
template <typename Answer, typename Read>
Status InChunks(size_t n, int threads, const Deadline& deadline, const std::string& what, Read read,
                const std::function<void(size_t, Span<const Answer>)>& emit) {
  constexpr size_t kChunk = 1024;
  constexpr size_t kChunksPerLook = 16;
  std::atomic<bool> expired{false};
  SplitWork(n, threads, 16384, [&](size_t, size_t begin, size_t end) {
    Answer answers[kChunk];
    for (size_t c = begin; c < end; c += kChunk) {
      if ((c - begin) % (kChunksPerLook * kChunk) == 0 && c > begin && (expired || deadline.Expired())) {
        expired = true;
        return;
      }
      const size_t m = std::min(kChunk, end - c);
      read(c, m, Span<Answer>(answers, m));
      emit(c, Span<const Answer>(answers, m));
    }
  });
  return expired ? deadline.Check(what) : Status::Ok();
}

}  // namespace

Status SampleBatchInChunks(const DistanceField& field, Span<const Vec3f> points_W, Interpolation interpolation,
                           int threads, const Deadline& deadline, const std::string& what,
                           const std::function<void(size_t, Span<const DistanceSample>)>& emit) {
  return InChunks<DistanceSample>(
      points_W.size(), threads, deadline, what,
      [&](size_t first, size_t m, Span<DistanceSample> out) {
        field.SampleBatch(points_W.subspan(first, m), interpolation, out);
      },
      emit);
}

Status CheckSpheresInChunks(const DistanceField& field, Span<const Sphere> spheres, float margin_m,
                            UnknownPolicy unknown, Interpolation interpolation, int threads, const Deadline& deadline,
                            const std::string& what, const std::function<void(size_t, Span<const SphereCheck>)>& emit) {
  return InChunks<SphereCheck>(
      spheres.size(), threads, deadline, what,
      [&](size_t first, size_t m, Span<SphereCheck> out) {
        CheckSpheres(field, spheres.subspan(first, m), margin_m, unknown, interpolation, out, /*gradients=*/false);
      },
      emit);
}

namespace {

// The first sphere `check` finds not free, in chunks on the stack.
template <typename CheckFree>
int FirstNotFreeInChunks(size_t n, CheckFree check) {
  constexpr size_t kChunk = 16;
  SphereCheck checks[kChunk];
  for (size_t begin = 0; begin < n; begin += kChunk) {
    const size_t m = std::min(kChunk, n - begin);
    check(begin, m, Span<SphereCheck>(checks, m));
    for (size_t k = 0; k < m; ++k) {
      if (!checks[k].free) return static_cast<int>(begin + k);
    }
  }
  return -1;
}

// The least clearance and verdicts of sphere checks made by `check`, in chunks on the stack.
template <typename Check>
SphereSetClearance LeastInChunks(size_t n, Check check) {
  constexpr size_t kChunk = 16;
  SphereCheck checks[kChunk];
  SphereSetClearance r;
  for (size_t begin = 0; begin < n; begin += kChunk) {
    const size_t m = std::min(kChunk, n - begin);
    check(begin, m, Span<SphereCheck>(checks, m));
    for (size_t k = 0; k < m; ++k) {
      const SphereCheck& c = checks[k];
      r.all_clear &= c.free;
      r.unobserved_clear |= c.free && c.state != Observation::kObserved;
      if (c.clearance_m < r.least_m) {
        r.least_m = c.clearance_m;
        r.least = static_cast<int>(begin + k);
      }
    }
  }
  return r;
}

}  // namespace

SphereSetClearance DistanceField::LeastClearance(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                                                 Interpolation interpolation) const {
  return LeastInChunks(spheres.size(), [&](size_t begin, size_t m, Span<SphereCheck> out) {
    CheckSpheres(*this, spheres.subspan(begin, m), margin_m, unknown, interpolation, out, /*gradients=*/false);
  });
}

SphereSetClearance SphereChecker::LeastClearance(Span<const Sphere> spheres, float margin_m,
                                                 UnknownPolicy unknown) const {
  return LeastInChunks(spheres.size(), [&](size_t begin, size_t m, Span<SphereCheck> out) {
    CheckClearances(spheres.subspan(begin, m), margin_m, unknown, out);
  });
}

int DistanceField::FirstNotClear(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                                 Interpolation interpolation) const {
  return FirstNotFreeInChunks(spheres.size(), [&](size_t begin, size_t m, Span<SphereCheck> out) {
    CheckSpheresFree(*this, spheres.subspan(begin, m), margin_m, unknown, interpolation, out);
  });
}

int SphereChecker::FirstNotFree(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown) const {
  // Sphere by sphere: what per-sphere checkers (the occupancy baselines) answer fastest.
  for (size_t i = 0; i < spheres.size(); ++i) {
    if (!Check(spheres[i], margin_m, unknown).free) return static_cast<int>(i);
  }
  return -1;
}

void SphereChecker::CheckBatch(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                               Span<SphereCheck> out) const {
  const size_t n = std::min(spheres.size(), out.size());
  for (size_t i = 0; i < n; ++i) out[i] = Check(spheres[i], margin_m, unknown);
}

}  // namespace clearance
