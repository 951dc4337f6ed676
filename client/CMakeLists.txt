# cairn_client: the thin client library (generated API, gRPC, codec; no PCL, no store).
add_library(cairn_client STATIC cairn_client.cpp)
target_include_directories(cairn_client PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cairn_client PUBLIC cairn_proto cairn_api gRPC::grpc++ PRIVATE cairn_health_proto)
add_subdirectory(cli)
