# cairn_test_support: helpers shared by the integration tests and the
# service benchmark (the real cairn-server as a child process; data paths).
add_library(cairn_test_support STATIC server_process.cpp)
target_include_directories(cairn_test_support PUBLIC ${CMAKE_SOURCE_DIR}/tests)
target_compile_definitions(cairn_test_support PRIVATE CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>")
