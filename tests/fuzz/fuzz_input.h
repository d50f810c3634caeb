#pragma once

// Shared pieces of the libFuzzer targets: the readers under test take file paths, so each input
// is written to one scratch file per process first.

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

namespace clearance::fuzz {

/// Writes the input to this process's scratch file with the given extension; returns its path.
inline std::string WriteScratch(const uint8_t* data, size_t size, const std::string& extension) {
  const std::string path = "/tmp/clearance-fuzz-" + std::to_string(getpid()) + extension;
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), size);
  return path;
}

/// A two-link arm with a revolute and a prismatic joint and sphere collisions: the fixed robot the
/// SRDF, sphere-file and archive inputs are read against.
inline constexpr const char* kArmUrdf = R"(<robot name="arm">
  <link name="base"><collision><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision></link>
  <link name="fore"><collision><geometry><box size="0.1 0.1 0.3"/></geometry></collision></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.4"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
</robot>)";

}  // namespace clearance::fuzz
