// PNG depth images: the 16-bit reader and the depth conversion on arbitrary bytes.
#include "clearance/mapping/io/png.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = clearance::fuzz::WriteScratch(data, size, ".png");
  (void)clearance::io::ReadPng16(path);
  (void)clearance::io::ReadDepthPng(path, 0.001f);
  return 0;
}
