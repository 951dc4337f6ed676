# Generated C++ for the public API. This file sits in the proto root so that
# protobuf_generate passes -I of this folder and names outputs relative to it
# (cairn/v1/cairn.pb.h), matching the import paths clients use.

# cairn_proto_library(name file.proto): messages + gRPC stubs as a library.
function(cairn_proto_library name proto)
  add_library(${name} STATIC ${proto})
  protobuf_generate(TARGET ${name} LANGUAGE cpp)
  protobuf_generate(TARGET ${name} LANGUAGE grpc
    GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
    PLUGIN protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>)
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
  target_link_libraries(${name} PUBLIC protobuf::libprotobuf gRPC::grpc++)
  # Generated code is not ours to warn about.
  target_compile_options(${name} PRIVATE -w)
endfunction()

# cairn_proto: the Cairn API. Nothing else.
cairn_proto_library(cairn_proto cairn/v1/cairn.proto)
# cairn_health_proto: a typed client stub for grpc.health.v1 (the server
# uses gRPC's built-in health service, not this code).
cairn_proto_library(cairn_health_proto grpc/health/v1/health.proto)
# cairn_reflection_proto: grpc.reflection.v1, served by cairn-server next to
# gRPC's built-in v1alpha (server/reflection_v1.cpp).
cairn_proto_library(cairn_reflection_proto grpc/reflection/v1/reflection.proto)
