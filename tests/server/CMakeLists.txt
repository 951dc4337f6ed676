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
target_link_libraries(test_cli PRIVATE cairn_base GTest::gtest_main)
target_compile_definitions(test_cli PRIVATE
  CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
  CAIRN_CLI_BIN="$<TARGET_FILE:cairn>"
  CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data"
  CAIRN_LEARNED_MODEL="${CMAKE_SOURCE_DIR}/models/cairn-learned.safetensors")
add_dependencies(test_cli cairn-server cairn)
add_test(NAME test_cli COMMAND test_cli)
set_tests_properties(test_cli PROPERTIES LABELS integration TIMEOUT 60)

# Robustness of the real binary: deadlines, cancelled/vanished clients,
# concurrent streams vs serial results, SIGKILL during ingest and resume.
add_executable(test_robustness test_robustness.cpp server_process.cpp)
target_link_libraries(test_robustness PRIVATE cairn_client cairn_base GTest::gtest_main)
target_compile_definitions(test_robustness PRIVATE
  CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
  CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
add_dependencies(test_robustness cairn-server)
add_test(NAME test_robustness COMMAND test_robustness)
set_tests_properties(test_robustness PROPERTIES LABELS integration TIMEOUT 150)

# IngestScans: chunked posed scans built into submaps by the server.
add_executable(test_ingest_scans test_ingest_scans.cpp server_process.cpp)
target_link_libraries(test_ingest_scans PRIVATE cairn_client cairn_base cairn_ingest GTest::gtest_main)
target_compile_definitions(test_ingest_scans PRIVATE
  CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
  CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
add_dependencies(test_ingest_scans cairn-server)
add_test(NAME test_ingest_scans COMMAND test_ingest_scans)
set_tests_properties(test_ingest_scans PROPERTIES LABELS integration TIMEOUT 180)

# The Python example client (client/python/) with stubs generated at build
# time from the same .proto into the build dir, and a ctest that runs it
# against the real server after the C++ CLI ingested a KITTI scan.
find_program(CAIRN_GRPC_PYTHON_PLUGIN grpc_python_plugin)
find_program(CAIRN_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(CAIRN_GRPC_PYTHON_PLUGIN AND CAIRN_SYSTEM_PYTHON)
  set(cairn_py_gen ${CMAKE_BINARY_DIR}/client/python/gen)
  set(cairn_py_proto ${CMAKE_SOURCE_DIR}/proto/cairn/v1/cairn.proto)
  add_custom_command(
    OUTPUT ${cairn_py_gen}/cairn/v1/cairn_pb2.py ${cairn_py_gen}/cairn/v1/cairn_pb2_grpc.py
    COMMAND ${CMAKE_COMMAND} -E make_directory ${cairn_py_gen}
    COMMAND ${Protobuf_PROTOC_EXECUTABLE} -I ${CMAKE_SOURCE_DIR}/proto
            --plugin=protoc-gen-grpc=${CAIRN_GRPC_PYTHON_PLUGIN}
            --grpc_out=${cairn_py_gen} --python_out=${cairn_py_gen} ${cairn_py_proto}
    DEPENDS ${cairn_py_proto}
    COMMENT "Python stubs of cairn.v1 into ${cairn_py_gen}")
  add_custom_target(cairn_python_stubs ALL
    DEPENDS ${cairn_py_gen}/cairn/v1/cairn_pb2.py ${cairn_py_gen}/cairn/v1/cairn_pb2_grpc.py)
  add_test(NAME test_python_client
    COMMAND ${CAIRN_SYSTEM_PYTHON} ${CMAKE_SOURCE_DIR}/client/python/test_example.py
            $<TARGET_FILE:cairn-server> $<TARGET_FILE:cairn> ${CMAKE_SOURCE_DIR}/../shared/data
            ${CMAKE_SOURCE_DIR}/client/python/cairn_example.py)
  set_tests_properties(test_python_client PROPERTIES LABELS integration TIMEOUT 120
    ENVIRONMENT "PYTHONPATH=${cairn_py_gen}")
else()
  message(STATUS "grpc_python_plugin or /usr/bin/python3 not found: no Python client test")
endif()

# cairn-server --config: YAML keys, flag overrides, unknown keys.
add_executable(test_server_config test_server_config.cpp server_process.cpp)
target_link_libraries(test_server_config PRIVATE cairn_client GTest::gtest_main)
target_compile_definitions(test_server_config PRIVATE CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>")
add_dependencies(test_server_config cairn-server)
add_test(NAME test_server_config COMMAND test_server_config)
set_tests_properties(test_server_config PROPERTIES LABELS integration TIMEOUT 90)

# The learned path over the service: Retriever / fusion queries, client-side latent queries.
add_executable(test_learned_service test_learned_service.cpp server_process.cpp)
target_link_libraries(test_learned_service PRIVATE cairn_client cairn_base cairn_store GTest::gtest_main)
target_compile_definitions(test_learned_service PRIVATE
  CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
  CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data"
  CAIRN_LEARNED_MODEL="${CMAKE_SOURCE_DIR}/models/cairn-learned.safetensors")
add_dependencies(test_learned_service cairn-server)
add_test(NAME test_learned_service COMMAND test_learned_service)
set_tests_properties(test_learned_service PROPERTIES LABELS integration TIMEOUT 180)
