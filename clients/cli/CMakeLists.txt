add_executable(clearance main.cc slice_image.cc)
target_link_libraries(clearance PRIVATE clearance_client clearance_mapping_io)
