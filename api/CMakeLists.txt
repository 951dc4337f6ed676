# cairn_api: what server and client share about the wire: cairn.v1 <-> core
# type mapping and the checks both sides apply (ids, limits, clouds, poses,
# learned features). Links the generated messages and the codecs; no gRPC
# runtime, no store, no place recognition.
add_library(cairn_api STATIC convert.cpp)
target_include_directories(cairn_api PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cairn_api PUBLIC cairn_proto cairn_codec)
