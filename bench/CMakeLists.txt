add_executable(bench_codec bench_codec.cpp)
target_link_libraries(bench_codec PRIVATE cairn_codec CLI11::CLI11)

add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE cairn_sim benchmark::benchmark)

add_executable(bench_ann bench_ann.cpp)
target_link_libraries(bench_ann PRIVATE cairn_place CLI11::CLI11)

# Learned codec and descriptor timings on models/cairn-learned*.safetensors.
add_executable(bench_learned bench_learned.cpp)
target_link_libraries(bench_learned PRIVATE cairn_learned cairn_base CLI11::CLI11)
target_compile_definitions(bench_learned PRIVATE CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# Learned codec (latent blobs) vs Draco: bits/point, Chamfer, timings.
add_executable(bench_compression bench_compression.cpp)
target_link_libraries(bench_compression PRIVATE cairn_place cairn_codec nlohmann_json::nlohmann_json CLI11::CLI11)
target_compile_definitions(bench_compression PRIVATE CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(bench_localize bench_localize.cpp)
target_link_libraries(bench_localize PRIVATE cairn_ingest CLI11::CLI11)

# Localize over loopback gRPC (the real cairn-server) vs the in-process core
# call on the same store, per scan form; throughput at 1/4/16 streams.
add_executable(bench_service bench_service.cpp)
target_link_libraries(bench_service PRIVATE cairn_test_support cairn_client cairn_ingest CLI11::CLI11)
target_compile_definitions(bench_service PRIVATE
  CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
  CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data"
  CAIRN_LEARNED_MODEL="${CMAKE_SOURCE_DIR}/models/cairn-learned.safetensors")
add_dependencies(bench_service cairn-server)

# Commit-to-queryable with two servers on one store, against a full index build.
add_executable(bench_fleet bench_fleet.cpp)
target_link_libraries(bench_fleet PRIVATE cairn_test_support cairn_client cairn_ingest CLI11::CLI11)
add_dependencies(bench_fleet cairn-server)

add_executable(bench_store bench_store.cpp)
target_link_libraries(bench_store PRIVATE cairn_test_support cairn_api cairn_ingest CLI11::CLI11)

# Fleet load against a running server (Localize streams + ingesting mappers).
add_executable(cairn-load cairn_load.cpp)
target_link_libraries(cairn-load PRIVATE cairn_client cairn_test_support cairn_api CLI11::CLI11 Threads::Threads)

# Camera query latency per JPEG (decode, ORB, bag of words, PnP) on a map with keyframes.
add_executable(bench_camera bench_camera.cpp)
target_link_libraries(bench_camera PRIVATE cairn_ingest CLI11::CLI11 ${OpenCV_LIBS})
target_include_directories(bench_camera SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

# Ingest cost per submap, stage by stage, and a batch on 1 and N threads.
add_executable(bench_ingest bench_ingest.cpp)
target_link_libraries(bench_ingest PRIVATE cairn_test_support cairn_place cairn_codec CLI11::CLI11)
