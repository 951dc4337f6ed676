add_executable(cairn-sim cairn_sim.cpp)
target_link_libraries(cairn-sim PRIVATE cairn_sim CLI11::CLI11)

add_executable(cairn-map cairn_map.cpp)
target_link_libraries(cairn-map PRIVATE cairn_ingest CLI11::CLI11)
