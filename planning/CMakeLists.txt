find_package(urdfdom REQUIRED)
find_package(NLopt REQUIRED)
find_library(CLEARANCE_TINYXML_LIBRARY tinyxml REQUIRED)  # SRDF (urdfdom parses with it too)
# Planning sees the map only through clearance_mapping_query (the query seam); the program that
# links planning also links the map implementation it checks against.
add_library(clearance_planning STATIC src/batch_checks.cc src/optimizer.cc src/pipeline.cc src/planner.cc src/robot_checker.cc src/robot_model.cc src/robot_loader.cc src/rrt_connect.cc src/self_collision.cc src/srdf.cc)
target_include_directories(clearance_planning PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# Nothing here reads errno after a math call: square roots may then be vectorised.
target_compile_options(clearance_planning PRIVATE -fno-math-errno)
# The robot-description decoders are what robot_fuzz feeds (see the root CMakeLists.txt).
set_source_files_properties(src/robot_model.cc src/robot_loader.cc src/srdf.cc PROPERTIES COMPILE_OPTIONS "${CLEARANCE_FUZZ_COVERAGE}")
target_link_libraries(clearance_planning
  PUBLIC clearance_mapping_query
  PRIVATE urdfdom::urdfdom_model yaml-cpp ${CLEARANCE_TINYXML_LIBRARY} clearance::ompl NLopt::nlopt)
clearance_export(clearance_planning planning)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
