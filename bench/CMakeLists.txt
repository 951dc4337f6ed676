add_executable(bench_codec bench_codec.cpp)
target_link_libraries(bench_codec PRIVATE cairn_codec CLI11::CLI11)

add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE cairn_sim benchmark::benchmark)

add_executable(bench_ann bench_ann.cpp)
target_link_libraries(bench_ann PRIVATE cairn_place CLI11::CLI11)

add_executable(bench_localize bench_localize.cpp)
target_link_libraries(bench_localize PRIVATE cairn_ingest CLI11::CLI11)
