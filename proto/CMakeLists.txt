# The public API, generated into its own target so that nothing else recompiles when it changes.
set(CLEARANCE_PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/clearance/v1/map_service.proto
                     ${CMAKE_CURRENT_SOURCE_DIR}/clearance/v1/planning_service.proto)
set(gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${gen})
set(srcs)
foreach(proto ${CLEARANCE_PROTOS})
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${proto})
  string(REGEX REPLACE "\\.proto$" "" stem ${rel})
  set(out ${gen}/${stem}.pb.cc ${gen}/${stem}.pb.h ${gen}/${stem}.grpc.pb.cc ${gen}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${out}
    COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --cpp_out=${gen} --grpc_out=${gen}
            --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin> ${proto}
    DEPENDS ${proto} ${CMAKE_CURRENT_SOURCE_DIR}/clearance/v1/map_service.proto protobuf::protoc gRPC::grpc_cpp_plugin
    COMMENT "protoc ${rel}")
  list(APPEND srcs ${out})
endforeach()
add_library(clearance_proto STATIC ${srcs})
target_include_directories(clearance_proto PUBLIC $<BUILD_INTERFACE:${gen}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(clearance_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to warn about.
target_compile_options(clearance_proto PRIVATE -w)
clearance_export(clearance_proto proto)
install(DIRECTORY ${gen}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(FILES ${CLEARANCE_PROTOS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/clearance/v1)

# Python stubs for clients/python (protoc's Python plugin and Debian's grpc_python_plugin).
find_program(CLEARANCE_GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(CLEARANCE_GRPC_PYTHON_PLUGIN)
  set(py ${CMAKE_BINARY_DIR}/python)
  set(py_out ${py}/clearance/v1/map_service_pb2.py ${py}/clearance/v1/map_service_pb2_grpc.py
             ${py}/clearance/v1/planning_service_pb2.py ${py}/clearance/v1/planning_service_pb2_grpc.py)
  add_custom_command(
    OUTPUT ${py_out}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${py}
    COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --python_out=${py} --grpc_python_out=${py}
            --plugin=protoc-gen-grpc_python=${CLEARANCE_GRPC_PYTHON_PLUGIN} ${CLEARANCE_PROTOS}
    DEPENDS ${CLEARANCE_PROTOS} protobuf::protoc
    COMMENT "protoc (Python) clearance/v1")
  add_custom_target(clearance_python_stubs ALL DEPENDS ${py_out})
else()
  message(STATUS "grpc_python_plugin not found: no Python stubs (install protobuf-compiler-grpc)")
endif()
