# The service implementation as a library (so tests and benchmarks can link
# it) and the cairn-server binary around it.
find_package(yaml-cpp REQUIRED CONFIG)  # --config files
# Tokens, roles and rate limits (libjwt stays in auth.cpp); also linked by
# tools/cairn-token, which signs tokens.
add_library(cairn_auth STATIC auth.cpp)
target_include_directories(cairn_auth PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cairn_auth PUBLIC cairn_base gRPC::grpc++ PRIVATE PkgConfig::JWT)
add_library(cairn_service STATIC config.cpp work_queue.cpp map_state.cpp status.cpp service.cpp
            ingest_service.cpp query_service.cpp fetch_service.cpp reflection_v1.cpp parse_status.cpp credentials.cpp
            metrics.cpp metrics_http.cpp log_format.cpp camera_wire.cpp)
target_include_directories(cairn_service PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cairn_service PUBLIC cairn_auth cairn_proto cairn_reflection_proto cairn_api cairn_ingest gRPC::grpc++ spdlog::spdlog
                      PRIVATE CLI11::CLI11 yaml-cpp Threads::Threads cpp-httplib)

add_executable(cairn-server main.cpp)
target_link_libraries(cairn-server PRIVATE cairn_service gRPC::grpc++_reflection spdlog::spdlog)
