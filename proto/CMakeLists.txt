# The network API. The generated protobuf + gRPC code is compiled once, here (it is heavy).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

add_library(cpfloc_proto STATIC cpfloc/v1/localization.proto cpfloc/transport.cc)
protobuf_generate(TARGET cpfloc_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET cpfloc_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=\$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
# Generated code is not ours to lint.
target_compile_options(cpfloc_proto PRIVATE -w)
# Include as "cpfloc/v1/localization.grpc.pb.h".
target_include_directories(cpfloc_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cpfloc_proto PUBLIC gRPC::grpc++ protobuf::libprotobuf cpfloc_util)
