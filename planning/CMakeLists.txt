find_package(urdfdom REQUIRED)
# Planning sees the map only through clearance_mapping_query (the query seam).
add_library(clearance_planning STATIC src/robot_model.cc)
target_include_directories(clearance_planning PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(clearance_planning
  PUBLIC clearance_mapping_query
  PRIVATE urdfdom::urdfdom_model yaml-cpp)
