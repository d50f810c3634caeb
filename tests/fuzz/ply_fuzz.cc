// PLY meshes and point clouds (ASCII and binary, either endianness) on arbitrary bytes.
#include "clearance/mapping/io/ply.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)clearance::io::ReadPly(clearance::fuzz::WriteScratch(data, size, ".ply"));
  return 0;
}
