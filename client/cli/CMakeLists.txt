# cairn: the command-line client of cairn-server. Thin by design: the client
# library, the file readers and submap builder (cairn_base) and the codec;
# no PCL, no store, no place recognition.
add_executable(cairn main.cpp cli_common.cpp ingest.cpp localize.cpp localize_images.cpp fetch.cpp)
target_link_libraries(cairn PRIVATE cairn_client cairn_base cairn_codec CLI11::CLI11)
