# Integration tests of the real cairn-server binary, driven over loopback
# with the real client library.
add_executable(test_server test_server.cpp server_process.cpp)
target_link_libraries(test_server PRIVATE cairn_client cairn_base GTest::gtest_main)
target_compile_definitions(test_server PRIVATE
  CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
  CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
add_dependencies(test_server cairn-server)
# One process: the suite starts one server and shares its map between tests.
add_test(NAME test_server COMMAND test_server)
set_tests_properties(test_server PROPERTIES LABELS integration TIMEOUT 120)

# The `cairn` CLI run as a child process against the real server.
add_executable(test_cli test_cli.cpp server_process.cpp)
target_link_libraries(test_cli PRIVATE GTest::gtest_main)
target_compile_definitions(test_cli PRIVATE
  CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
  CAIRN_CLI_BIN="$<TARGET_FILE:cairn>"
  CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
add_dependencies(test_cli cairn-server cairn)
add_test(NAME test_cli COMMAND test_cli)
set_tests_properties(test_cli PROPERTIES LABELS integration TIMEOUT 60)
