# The C++ client: depends only on the generated API.
add_library(clearance_client STATIC src/client.cc)
target_include_directories(clearance_client PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(clearance_client PUBLIC clearance_proto)
clearance_export(clearance_client client)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# The OMPL adapter, for planners that run OMPL themselves (a separate target: OMPL is heavy).
add_library(clearance_client_ompl STATIC src/ompl_adapter.cc)
target_link_libraries(clearance_client_ompl PUBLIC clearance_client clearance::ompl)
