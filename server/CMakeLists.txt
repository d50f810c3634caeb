# Everything of the daemon but main(), so that tests can link it.
add_library(clearance_server STATIC
  background.cc
  config.cc
  convert.cc
  daemon.cc
  map_core.cc
  map_service.cc
  planning_service.cc
)
target_include_directories(clearance_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(clearance_server
  PUBLIC clearance_mapping clearance_mapping_io clearance_occupancy clearance_planning clearance_proto
  PRIVATE yaml-cpp gRPC::grpc++_reflection Threads::Threads)
target_compile_options(clearance_server PRIVATE ${CLEARANCE_FUZZ_COVERAGE})

add_executable(clearanced main.cc)
target_link_libraries(clearanced PRIVATE clearance_server)
