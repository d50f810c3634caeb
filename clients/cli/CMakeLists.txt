# Dataset frames as scan messages: the CLI's replay and the service benchmark send the same.
add_library(clearance_frame_message STATIC frame_message.cc)
target_include_directories(clearance_frame_message PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(clearance_frame_message PUBLIC clearance_client clearance_mapping_io)

add_executable(clearance main.cc cli_common.cc plan_commands.cc slice_image.cc)
target_link_libraries(clearance PRIVATE clearance_frame_message)
