#pragma once

#include <cstdint>
#include <limits>

#include "clearance/mapping/types.h"

namespace clearance {

/// Whether a query point lies in space the map has observed. Unknown space is a state of the
/// answer, never a silent number: the caller decides what it means (planning: occupied by default).
enum class Observation : uint8_t {
  kUnknown = 0,   // not observed: distance_m only bounds known obstacles (see DistanceSample)
  kObserved = 1,  // observed: distance_m is the map's signed distance
};

/// What a sphere touching unknown space counts as. The caller chooses; planning defaults to occupied.
enum class UnknownPolicy : uint8_t {
  kOccupied = 0,  // unknown space is an obstacle: such a sphere is not free
  kFree = 1,      // unknown space is free: only the observed distance (if any) decides
};

/// How a distance between voxel centres is read.
enum class Interpolation : uint8_t {
  kNearest = 0,    // the value of the voxel containing the point
  kTrilinear = 1,  // trilinear between the 8 surrounding voxel centres (all must be observed)
};

/// One answer of a distance field. Where the state is kUnknown, distance_m is the distance to the
/// nearest obstacle the field knows without having observed it (a known primitive of a
/// CombinedField), +infinity when there is none: a lower bound for "free under UnknownPolicy::kFree",
/// never a perceived distance.
struct DistanceSample {
  float distance_m{std::numeric_limits<float>::infinity()};  // signed distance to the nearest obstacle; < 0 inside
  Vec3f gradient_W{Vec3f::Zero()};  // unit gradient of the (trilinear) distance, zero where undefined
  Observation state{Observation::kUnknown};
};

/// What a distance field can answer, stated as data (STYLE §5).
struct FieldCapabilities {
  bool exact_euclidean{false};  // distances are Euclidean to the map's surface sites (not quasi-Euclidean)
  bool has_gradient{false};     // gradient_W is filled
  float max_distance_m{0.0f};   // distances saturate here
  float resolution_m{0.0f};     // voxel size of the underlying grid
  // Nothing is perceived (the ESDF is empty): the distance reported at unknown points — that of the
  // known obstacles — bounds every obstacle there is, so it may certify motions.
  bool unknown_distance_bounds_all{false};
};

/// Whether a sphere of radius_m centred where the field answered s is clear of margin_m: its
/// clearance (distance − radius) exceeds the margin, and its centre is observed unless unknown
/// space counts as free. The one rule every sphere check decides `free` by.
inline bool SphereClear(const DistanceSample& s, float radius_m, float margin_m, UnknownPolicy unknown) {
  return s.distance_m - radius_m > margin_m && (s.state == Observation::kObserved || unknown == UnknownPolicy::kFree);
}

/// What one state check asks of spheres (x, y, z, r): their least clearance (distance at the
/// centre − r) and whether each is clear of a margin.
struct SphereSetClearance {
  float least_m{std::numeric_limits<float>::infinity()};  // the least clearance
  int least{-1};                                          // the first sphere with it (-1: none below ∞)
  bool all_clear{true};                                   // every sphere is clear, as FirstNotClear decides it
  bool unobserved_clear{false};  // some sphere is clear with its centre unobserved (UnknownPolicy::kFree)
};

/// A signed distance field that planning queries. Thread-safe; never allocates per call.
/// Every field provides three methods: Sample, SampleBatch and capabilities. The other four have
/// defaults written in terms of those (sphere_check.cc) and answer the same; a field overrides
/// them only to answer faster (the ESDF's compact copy bounds whole regions, CombinedField reads
/// its two fields once each).
class DistanceField {
 public:
  virtual ~DistanceField() = default;
  /// The signed distance and gradient at p_W (world frame, metres).
  virtual DistanceSample Sample(const Vec3f& p_W, Interpolation interpolation) const = 0;
  /// Sample for each point; out.size() must equal points_W.size().
  virtual void SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const = 0;
  /// SampleBatch without gradients (gradient_W is left unspecified): what collision checks need,
  /// cheaper where the field computes gradients.
  virtual void SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                               Span<DistanceSample> out) const {
    SampleBatch(points_W, interpolation, out);
  }
  /// SampleDistances for callers that only ask "is the distance at points_W[i] above
  /// thresholds[i]": where the field proves that cheaply (by per-region or per-obstacle lower
  /// bounds), out[i] may hold such a bound — above the threshold, at most the distance
  /// SampleDistances answers, with the state it answers — instead of the distance. Every other
  /// answer is SampleDistances'. So "above the threshold", observed or not, is decided exactly as
  /// from SampleDistances. thresholds.size() must equal points_W.size().
  virtual void SampleDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds,
                                    Interpolation interpolation, Span<DistanceSample> out) const {
    (void)thresholds;
    SampleDistances(points_W, interpolation, out);
  }
  /// The first i whose sphere spheres[i] = (x, y, z, r) is not clear: the distance at its centre
  /// minus r is not above margin_m, or (unless unknown is UnknownPolicy::kFree) the centre is not observed —
  /// decided exactly as from SampleDistances; -1 when every sphere is clear. What validity checks
  /// ask: it stops at the first sphere that is not clear, and fields that bound regions answer it
  /// without copying a point, a threshold or a sample per sphere.
  virtual int FirstNotClear(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                            Interpolation interpolation) const;
  /// The least clearance of spheres (x, y, z, r) and their verdicts against margin_m, as from
  /// SampleDistances: fields that bound regions read exactly only the spheres that may hold it or
  /// decide a verdict.
  virtual SphereSetClearance LeastClearance(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                                            Interpolation interpolation) const;
  virtual FieldCapabilities capabilities() const = 0;
};

}  // namespace clearance
