add_library(clearance_occupancy STATIC
  src/occupancy_map.cc
  src/octree_checkers.cc
  src/perceive.cc
)
target_include_directories(clearance_occupancy PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(clearance_occupancy SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(clearance_occupancy PUBLIC clearance_mapping ${OCTOMAP_LIBRARIES} PRIVATE fcl)
