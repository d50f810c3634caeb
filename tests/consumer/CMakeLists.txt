# A program outside the clearance tree, built against an installed clearance (scripts/test.sh:
# cmake --install, then this project with CMAKE_PREFIX_PATH at the prefix).
cmake_minimum_required(VERSION 3.22)
project(clearance_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(clearance 0.1 REQUIRED)
add_executable(consumer consumer.cc)
target_link_libraries(consumer PRIVATE clearance::mapping)
