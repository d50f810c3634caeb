# The shared vocabulary and the query seam (query/include): the only mapping headers planning
# may see, and the seam's default methods (query/src/sphere_check.cc). Work split over kept
# threads (clearance/mapping/parallel.h) is a library of its own, for every layer.
set(query_include $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/query/include>
                  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
add_library(clearance_parallel STATIC query/src/parallel.cc)
target_include_directories(clearance_parallel PUBLIC ${query_include})
target_link_libraries(clearance_parallel PRIVATE Threads::Threads)

add_library(clearance_mapping_query STATIC query/src/sphere_check.cc)
target_include_directories(clearance_mapping_query PUBLIC ${query_include}
                                                   $<BUILD_INTERFACE:${CLEARANCE_GENERATED_INCLUDE_DIR}>)
target_link_libraries(clearance_mapping_query PUBLIC Eigen3::Eigen clearance_parallel)
# Eigen's fixed-size types are laid out by the instruction set (AVX aligns them to 32 bytes): a
# program that uses the installed headers compiles with the flags the libraries were built with.
if(CLEARANCE_NATIVE AND CLEARANCE_HAS_MARCH_NATIVE)
  target_compile_options(clearance_mapping_query INTERFACE $<INSTALL_INTERFACE:-march=native>)
endif()

add_library(clearance_mapping STATIC
  src/compact_esdf_field.cc
  src/esdf_batch.cc
  src/esdf_field.cc
  src/esdf_incremental.cc
  src/esdf_quasi.cc
  src/esdf_integrator.cc
  src/grid_sample.cc
  src/known_obstacles.cc
  src/layer.cc
  src/map_snapshot.cc
  src/mapper.cc
  src/mesher.cc
  src/projective_tsdf_integrator.cc
  src/region.cc
  src/raycast_tsdf_integrator.cc
  src/scene.cc
  src/sensor.cc
  src/surface_returns.cc
  src/triangle_mesh.cc
  src/tsdf_integrator.cc
)
target_include_directories(clearance_mapping PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                             PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(clearance_mapping
  PUBLIC clearance_mapping_query absl::flat_hash_map absl::flat_hash_set absl::hash
  PRIVATE Threads::Threads)
# The primitives' distances are computed by one point (scene.cc) and by lanes of points
# (known_obstacles.cc) with the same formulas: without contraction into fused multiply-adds, which
# a compiler may choose differently at each place it inlines them, both round alike, to the bit.
# The lane loops take square roots and nothing there reads errno, so they vectorise.
set_source_files_properties(src/scene.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
set_source_files_properties(src/known_obstacles.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")

clearance_export(clearance_parallel parallel)
clearance_export(clearance_mapping_query mapping_query)
clearance_export(clearance_mapping mapping)
install(DIRECTORY include/ query/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

add_subdirectory(io)
add_subdirectory(occupancy)
