add_library(clearance_mapping_io STATIC
  src/dataset.cc
  src/map_file.cc
  src/ply.cc
  src/png.cc
)
target_include_directories(clearance_mapping_io PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(clearance_mapping_io PUBLIC clearance_mapping PRIVATE PNG::PNG SQLite::SQLite3)
target_compile_options(clearance_mapping_io PRIVATE ${CLEARANCE_FUZZ_COVERAGE})
clearance_export(clearance_mapping_io mapping_io)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
