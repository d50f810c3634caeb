add_executable(clearance-bench clearance_bench.cc esdf_bench.cc query_bench.cc service_bench.cc soak_bench.cc deadline_bench.cc checks_bench.cc plan_bench.cc motion_bench_maker.cc tsdf_bench.cc)
target_include_directories(clearance-bench SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(clearance-bench PRIVATE clearance_mapping clearance_mapping_io clearance_occupancy clearance_frame_message clearance_planning clearance_cli_common LibArchive::LibArchive yaml-cpp Threads::Threads)
add_dependencies(clearance-bench clearanced)  # the service benchmark starts it
