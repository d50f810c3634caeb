cmake_minimum_required(VERSION 3.22)
project(clearance VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(CLEARANCE_NATIVE "Optimise for the building machine (-march=native)" ON)
option(CLEARANCE_TSAN "Build with ThreadSanitizer" OFF)
option(CLEARANCE_BUILD_TESTS "Build the GoogleTest suites" ON)
option(CLEARANCE_BUILD_BENCH "Build clearance-bench" ON)
option(CLEARANCE_FUZZ "Build the fuzz targets as libFuzzer programs (clang; see scripts/fuzz.sh)" OFF)
set(CLEARANCE_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined (empty = none)")

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(CLEARANCE_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native CLEARANCE_HAS_MARCH_NATIVE)
  if(CLEARANCE_HAS_MARCH_NATIVE)
    add_compile_options(-march=native)
  endif()
endif()
if(CLEARANCE_SANITIZE)
  # Every finding stops the test that made it (no recovery), so CI fails on the first report.
  add_compile_options(-fsanitize=${CLEARANCE_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=${CLEARANCE_SANITIZE})
endif()
if(CLEARANCE_FUZZ)
  # libFuzzer's coverage where the fuzz targets decode and validate: the map file, image and cloud
  # readers, robot descriptions, the service's conversions and handlers, and the harnesses
  # (targets add ${CLEARANCE_FUZZ_COVERAGE}). The numeric core stays uninstrumented, so the whole
  # sanitizer suite in the same build runs at its speed. Only the fuzz programs link libFuzzer.
  set(CLEARANCE_FUZZ_COVERAGE -fsanitize=fuzzer-no-link)
endif()
if(CLEARANCE_TSAN)
  add_compile_options(-fsanitize=thread -g1)
  add_link_options(-fsanitize=thread)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(absl REQUIRED)
find_package(PNG REQUIRED)
find_package(octomap REQUIRED)
find_package(fcl REQUIRED)
find_package(Threads REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(LibArchive REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(CLI11 2.1 CONFIG REQUIRED)  # the command lines of `clearance` (and nothing installed)
# OMPL as one imported target. Its CMake file also lists Boost libraries for static linking,
# some of whose development links Debian does not install with libompl-dev; the shared libompl
# carries those dependencies itself.
find_path(CLEARANCE_OMPL_INCLUDE_DIR ompl/config.h PATH_SUFFIXES ompl-1.5 REQUIRED)
find_library(CLEARANCE_OMPL_LIBRARY NAMES ompl REQUIRED)
add_library(clearance::ompl INTERFACE IMPORTED)
target_include_directories(clearance::ompl SYSTEM INTERFACE ${CLEARANCE_OMPL_INCLUDE_DIR})
target_link_libraries(clearance::ompl INTERFACE ${CLEARANCE_OMPL_LIBRARY} Eigen3::Eigen)

# The libraries others embed: clearance:: ALIAS targets here, the same names from an installed
# package (find_package(clearance); cmake --install build --prefix DIR).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(CLEARANCE_GENERATED_INCLUDE_DIR ${CMAKE_BINARY_DIR}/include)
configure_file(cmake/version.h.in ${CLEARANCE_GENERATED_INCLUDE_DIR}/clearance/version.h @ONLY)
install(FILES ${CLEARANCE_GENERATED_INCLUDE_DIR}/clearance/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/clearance)
function(clearance_export target name)
  add_library(clearance::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  install(TARGETS ${target} EXPORT clearanceTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endfunction()

add_subdirectory(mapping)
add_subdirectory(planning)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(clients)

set(CLEARANCE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/clearance)
install(EXPORT clearanceTargets NAMESPACE clearance:: DESTINATION ${CLEARANCE_CMAKE_DIR})
configure_package_config_file(cmake/clearanceConfig.cmake.in ${CMAKE_BINARY_DIR}/clearanceConfig.cmake
                              INSTALL_DESTINATION ${CLEARANCE_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/clearanceConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/clearanceConfig.cmake ${CMAKE_BINARY_DIR}/clearanceConfigVersion.cmake
        DESTINATION ${CLEARANCE_CMAKE_DIR})
install(TARGETS clearanced clearance RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(CLEARANCE_BUILD_BENCH)
  add_subdirectory(tests/bench)
endif()

if(CLEARANCE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(tests/fuzz)  # after enable_testing: it registers the regression runs
