# Shared test helpers (analytic scenes, tolerances, the shared/ data locator).
add_library(clearance_test_support STATIC support/test_support.cc)
target_include_directories(clearance_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(clearance_test_support PUBLIC clearance_mapping clearance_mapping_io)
if(CLEARANCE_SANITIZE)  # see kUnderSanitizer in support/test_support.h
  target_compile_definitions(clearance_test_support PUBLIC CLEARANCE_UNDER_SANITIZER=1)
endif()
target_compile_definitions(clearance_test_support PUBLIC
  CLEARANCE_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")

include(GoogleTest)
function(clearance_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE clearance_test_support GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

clearance_test(mapping_tests
  mapping/esdf_batch_test.cc
  mapping/esdf_incremental_test.cc
  mapping/index_test.cc
  mapping/known_obstacles_test.cc
  mapping/layer_test.cc
  mapping/scene_test.cc
  mapping/surface_returns_test.cc
  mapping/tsdf_integrator_test.cc
  mapping/mesher_test.cc
  mapping/parallel_test.cc
  mapping/region_test.cc
)
clearance_test(mapping_io_tests
  mapping/io/ply_test.cc
  mapping/io/png_test.cc
  mapping/io/dataset_test.cc
  mapping/io/map_file_test.cc
)
find_package(ZLIB REQUIRED)  # the PNG test patches a header's CRC
target_link_libraries(mapping_io_tests PRIVATE ZLIB::ZLIB SQLite::SQLite3)
# The concurrency test also runs in a ThreadSanitizer build (scripts/test.sh, -DCLEARANCE_TSAN=ON).
clearance_test(snapshot_tests mapping/map_snapshot_test.cc)
clearance_test(occupancy_tests mapping/occupancy/occupancy_map_test.cc mapping/occupancy/perceive_test.cc
               mapping/occupancy/sphere_checker_contract_test.cc)
target_link_libraries(occupancy_tests PRIVATE clearance_occupancy)

clearance_test(server_tests
  server/service_fixture.cc
  server/service_test.cc
  server/background_test.cc
  server/config_test.cc
  server/convert_test.cc
  server/daemon_test.cc
  server/hostile_input_test.cc
  server/ompl_adapter_test.cc
  server/planning_service_test.cc
  server/viewer_test.cc
)
target_link_libraries(server_tests PRIVATE clearance_server clearance_client clearance_client_ompl clearance_view
                      clearance_frame_message)
target_compile_definitions(server_tests PRIVATE CLEARANCED_PATH="$<TARGET_FILE:clearanced>")
add_dependencies(server_tests clearanced)

# The Python client against a live daemon, with Debian's interpreter and python3-grpcio.
if(TARGET clearance_python_stubs AND EXISTS /usr/bin/python3)
  add_test(NAME PythonClient.EndToEnd
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/client_test.py
                   $<TARGET_FILE:clearanced> ${CMAKE_BINARY_DIR}/python)
  set_tests_properties(PythonClient.EndToEnd PROPERTIES TIMEOUT 300)
  add_test(NAME PythonClient.PipInstallsAndTheExampleRunsWithoutPythonPath
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/pip_install_test.py ${CMAKE_SOURCE_DIR}
                   $<TARGET_FILE:clearanced> ${CMAKE_BINARY_DIR}/pip-install-test)
  set_tests_properties(PythonClient.PipInstallsAndTheExampleRunsWithoutPythonPath
                       PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# The benchmark plots from the committed results (skipped without python3-matplotlib).
if(EXISTS /usr/bin/python3)
  add_test(NAME PlotBench.WritesEveryPlotFromTheCommittedResults
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/plot_bench_test.py ${CMAKE_SOURCE_DIR}
                   ${CMAKE_BINARY_DIR}/plot-bench-test)
  set_tests_properties(PlotBench.WritesEveryPlotFromTheCommittedResults PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
  add_test(NAME Cli.EndToEnd
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/cli_test.py $<TARGET_FILE:clearance>
                   $<TARGET_FILE:clearanced> ${CMAKE_BINARY_DIR}/cli-test)
  # The longest single test (over a minute under a sanitizer): first, so that it does not run alone
  # at the end of a fresh build's ctest -j (which has no timings yet to order by).
  set_tests_properties(Cli.EndToEnd PROPERTIES TIMEOUT 300 COST 1000)
  if(CLEARANCE_SANITIZE)  # see kUnderSanitizer in support/test_support.h
    set_tests_properties(Cli.EndToEnd PROPERTIES ENVIRONMENT CLEARANCE_UNDER_SANITIZER=1 TIMEOUT 600)
  endif()
  # The README's guarantees tables are what bench-results/ holds.
  add_test(NAME Readme.GuaranteesTableIsGeneratedFromBenchResults
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/guarantees-table.py --check
                   --readme ${CMAKE_SOURCE_DIR}/README.md --results ${CMAKE_SOURCE_DIR}/bench-results)
endif()

clearance_test(planning_tests planning/robot_model_test.cc planning/robot_loader_test.cc planning/robot_checker_test.cc planning/planner_test.cc
  planning/optimizer_test.cc planning/problem_validity_test.cc planning/rrt_connect_test.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/bench/motion_bench_maker.cc)
target_link_libraries(planning_tests PRIVATE clearance_planning clearance_occupancy LibArchive::LibArchive yaml-cpp)
# rrt_connect_test.cc tests the planner's sampling domain, an internal part of the library.
target_include_directories(planning_tests PRIVATE ${PROJECT_SOURCE_DIR}/planning/src)
target_link_libraries(planning_tests PRIVATE clearance::ompl)
