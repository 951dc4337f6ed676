# Tool libraries: the simulator and the evaluator live here, beside the
# tools that use them, because the server never links them.
add_subdirectory(sim)
add_subdirectory(eval)

add_executable(cairn-sim cairn_sim.cpp)
target_link_libraries(cairn-sim PRIVATE cairn_sim CLI11::CLI11)

add_executable(cairn-map cairn_map.cpp)
target_link_libraries(cairn-map PRIVATE cairn_ingest CLI11::CLI11)

# The evaluator is a tool: it links the simulator-free core and the eval lib, never the server.
add_executable(cairn-eval cairn_eval.cpp)
target_link_libraries(cairn-eval PRIVATE cairn_ingest cairn_eval CLI11::CLI11)

# Signs bearer tokens for the server's auth (server/auth.h).
add_executable(cairn-token cairn_token.cpp)
target_link_libraries(cairn-token PRIVATE cairn_auth CLI11::CLI11)

# Trains the camera path's visual vocabulary (models/cairn-vocab.safetensors).
add_executable(cairn-vocab cairn_vocab.cpp)
target_link_libraries(cairn-vocab PRIVATE cairn_camera CLI11::CLI11)
