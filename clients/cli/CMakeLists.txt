# Dataset frames as scan messages: the CLI's replay and the service benchmark send the same.
add_library(clearance_frame_message STATIC frame_message.cc)
target_include_directories(clearance_frame_message PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(clearance_frame_message PUBLIC clearance_client clearance_mapping_io)

# How the commands print failures and read numbers; their CLI11 validators (cli_options.h). The
# benchmarks' command line uses the same.
add_library(clearance_cli_common STATIC cli_common.cc)
target_include_directories(clearance_cli_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(clearance_cli_common PUBLIC clearance_client CLI11::CLI11)

# `clearance view`: the HTTP server and the page built into it (clients/viewer/).
set(viewer_dir ${CMAKE_CURRENT_SOURCE_DIR}/../viewer)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cc
  COMMAND ${CMAKE_COMMAND} -DINDEX=${viewer_dir}/index.html -DJS=${viewer_dir}/viewer.js
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/view_assets.cc -P ${viewer_dir}/embed.cmake
  DEPENDS ${viewer_dir}/index.html ${viewer_dir}/viewer.js ${viewer_dir}/embed.cmake
  COMMENT "Embedding the viewer page")
add_library(clearance_view STATIC view_server.cc ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cc)
target_include_directories(clearance_view PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(clearance_view PUBLIC clearance_cli_common)

add_executable(clearance main.cc plan_commands.cc slice_image.cc)
target_link_libraries(clearance PRIVATE clearance_frame_message clearance_view CLI11::CLI11)
