// MotionBenchMaker archives (tar, possibly compressed, of scene and request YAML files), read
// against a fixed arm.
#include "../bench/motion_bench_maker.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const auto arm = *clearance::planning::RobotModel::FromUrdf(clearance::fuzz::kArmUrdf);
  (void)clearance::bench::ReadMotionBenchMaker(clearance::fuzz::WriteScratch(data, size, ".tar"), *arm);
  return 0;
}
