# The shared vocabulary and the query seam: the only mapping headers planning may see.
add_library(clearance_mapping_query INTERFACE)
target_include_directories(clearance_mapping_query INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(clearance_mapping_query INTERFACE Eigen3::Eigen)

add_library(clearance_mapping STATIC
  src/compact_esdf_field.cc
  src/esdf_batch.cc
  src/esdf_field.cc
  src/esdf_incremental.cc
  src/esdf_quasi.cc
  src/esdf_integrator.cc
  src/known_obstacles.cc
  src/layer.cc
  src/map_snapshot.cc
  src/mapper.cc
  src/mesher.cc
  src/parallel_for.cc
  src/projective_tsdf_integrator.cc
  src/region.cc
  src/raycast_tsdf_integrator.cc
  src/scene.cc
  src/sensor.cc
  src/sphere_check.cc
  src/surface_returns.cc
  src/triangle_mesh.cc
  src/tsdf_integrator.cc
)
target_include_directories(clearance_mapping PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                             PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(clearance_mapping
  PUBLIC clearance_mapping_query absl::flat_hash_map absl::flat_hash_set absl::hash
  PRIVATE Threads::Threads)

add_subdirectory(io)
add_subdirectory(occupancy)
