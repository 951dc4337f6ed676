# Generated C++ for the public API. This file sits in the proto root so that
# protobuf_generate passes -I of this folder and names outputs relative to it
# (cairn/v1/cairn.pb.h), matching the import paths clients use.

# cairn_proto: the Cairn API (messages + gRPC stubs). Nothing else.
add_library(cairn_proto STATIC cairn/v1/cairn.proto)
protobuf_generate(TARGET cairn_proto LANGUAGE cpp)
protobuf_generate(TARGET cairn_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>)
target_include_directories(cairn_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(cairn_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to warn about.
target_compile_options(cairn_proto PRIVATE -w)

# cairn_health_proto: a typed client stub for grpc.health.v1 (the server
# uses gRPC's built-in health service, not this code).
add_library(cairn_health_proto STATIC grpc/health/v1/health.proto)
protobuf_generate(TARGET cairn_health_proto LANGUAGE cpp)
protobuf_generate(TARGET cairn_health_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>)
target_include_directories(cairn_health_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(cairn_health_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(cairn_health_proto PRIVATE -w)

# cairn_reflection_proto: grpc.reflection.v1, served by cairn-server next to
# gRPC's built-in v1alpha (server/reflection_v1.cpp).
add_library(cairn_reflection_proto STATIC grpc/reflection/v1/reflection.proto)
protobuf_generate(TARGET cairn_reflection_proto LANGUAGE cpp)
protobuf_generate(TARGET cairn_reflection_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>)
target_include_directories(cairn_reflection_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(cairn_reflection_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(cairn_reflection_proto PRIVATE -w)
