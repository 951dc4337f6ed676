# Integration tests of the real cairn-server binary, driven over loopback
# with the real client library (or the real `cairn` CLI). Each GoogleTest
# case is its own ctest entry; a case that skipped (no data) shows as skipped.

# cairn_add_server_test(name source timeout_s extra_libs...)
# CAIRN_SERIAL set: the binary's tests run alone (they stop shared services).
function(cairn_add_server_test name source timeout)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE cairn_test_support cairn_client cairn_base GTest::gtest_main ${ARGN})
  target_compile_definitions(${name} PRIVATE
    CAIRN_SERVER_BIN="$<TARGET_FILE:cairn-server>"
    CAIRN_CLI_BIN="$<TARGET_FILE:cairn>"
    CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data"
    CAIRN_LEARNED_MODEL="${CMAKE_SOURCE_DIR}/models/cairn-learned.safetensors"
    CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(${name} cairn-server cairn)
  math(EXPR timeout "${timeout} * ${CAIRN_TIMEOUT_SCALE}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS integration TIMEOUT ${timeout} SKIP_REGULAR_EXPRESSION "${CAIRN_GTEST_SKIPPED}"
                                  RUN_SERIAL ${CAIRN_SERIAL})
endfunction()
set(CAIRN_SERIAL FALSE)

cairn_add_server_test(test_server test_server.cpp 120 cairn_health_proto cairn_reflection_proto)
# The protocol as an outside client meets it, no data needed: health,
# reflection, hostile payloads, limits, ids, statuses, acked ingest.
cairn_add_server_test(test_protocol test_protocol.cpp 120 cairn_codec cairn_health_proto cairn_reflection_proto)
# Two servers on one PostgreSQL map (run under scripts/with-postgres.sh).
cairn_add_server_test(test_fleet test_fleet.cpp 120)
# PostgreSQL crashed and restarted under a running server.
set(CAIRN_SERIAL TRUE)
cairn_add_server_test(test_store_outage test_store_outage.cpp 120)
set(CAIRN_SERIAL FALSE)
# cairn-map backup / restore on both backends, online, answers compared.
cairn_add_server_test(test_backup test_backup.cpp 120)
target_compile_definitions(test_backup PRIVATE CAIRN_MAP_BIN="$<TARGET_FILE:cairn-map>")
add_dependencies(test_backup cairn-map)
# TLS, mTLS, tokens and roles, certificate reload, clock skew (faketime),
# rate limits: a throwaway PKI from scripts/make-test-certs.sh.
cairn_add_server_test(test_auth test_auth.cpp 180 cairn_auth cairn_reflection_proto)
target_compile_definitions(test_auth PRIVATE CAIRN_TOKEN_BIN="$<TARGET_FILE:cairn-token>")
add_dependencies(test_auth cairn-token)
# /metrics (promtool, a real Prometheus scrape on loopback) and JSON logs.
cairn_add_server_test(test_operations test_operations.cpp 120 nlohmann_json::nlohmann_json)
# The `cairn` CLI run as a child process against the real server.
cairn_add_server_test(test_cli test_cli.cpp 60)
# Deadlines, cancelled/vanished clients, concurrent streams vs serial
# results, SIGKILL during ingest and resume.
cairn_add_server_test(test_robustness test_robustness.cpp 150)
# IngestScans: chunked posed scans built into submaps by the server.
cairn_add_server_test(test_ingest_scans test_ingest_scans.cpp 180 cairn_ingest)
# cairn-server --config: YAML keys, flag overrides, unknown keys.
cairn_add_server_test(test_server_config test_server_config.cpp 90)
# The learned path over the service: Retriever / fusion queries, client-side latent queries.
cairn_add_server_test(test_learned_service test_learned_service.cpp 180 cairn_store)
# Camera queries over the service: TUM RGB-D keyframes, camera-only queries, bad images.
cairn_add_server_test(test_camera_service test_camera_service.cpp 180 cairn_camera cairn_image ${OpenCV_LIBS})
target_compile_definitions(test_camera_service PRIVATE CAIRN_PY_GEN="${CMAKE_BINARY_DIR}/client/python/gen")

# The Python example client (client/python/) with stubs generated at build
# time from the same .proto into the build dir, and a ctest that runs it
# against the real server after the C++ CLI ingested a KITTI scan. Without
# grpc_python_plugin the test still exists and reports itself skipped.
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
  math(EXPR python_timeout "120 * ${CAIRN_TIMEOUT_SCALE}")
  set_tests_properties(test_python_client PROPERTIES LABELS integration TIMEOUT ${python_timeout} SKIP_RETURN_CODE 77
    ENVIRONMENT "PYTHONPATH=${cairn_py_gen}")
else()
  add_test(NAME test_python_client COMMAND sh -c
    "echo 'skipped: grpc_python_plugin (Debian package python3-grpc-tools? see scripts/setup.sh) or /usr/bin/python3 not found'; exit 77")
  set_tests_properties(test_python_client PROPERTIES LABELS integration SKIP_RETURN_CODE 77)
endif()
