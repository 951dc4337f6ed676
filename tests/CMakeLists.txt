include(GoogleTest)
# Time limits, scaled in the sanitizer build (CAIRN_TIMEOUT_SCALE).
math(EXPR CAIRN_T60 "60 * ${CAIRN_TIMEOUT_SCALE}")
math(EXPR CAIRN_T120 "120 * ${CAIRN_TIMEOUT_SCALE}")
math(EXPR CAIRN_T300 "300 * ${CAIRN_TIMEOUT_SCALE}")
math(EXPR CAIRN_T600 "600 * ${CAIRN_TIMEOUT_SCALE}")
math(EXPR CAIRN_T1500 "1500 * ${CAIRN_TIMEOUT_SCALE}")

# A test that called GTEST_SKIP shows as skipped in ctest, never as passed.
set(CAIRN_GTEST_SKIPPED "\\[  SKIPPED \\]" CACHE INTERNAL "")

# cairn_add_test(name source libs...): one ctest entry per GoogleTest case.
function(cairn_add_test name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} cairn_test_support GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE CAIRN_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT ${CAIRN_T60}
                       PROPERTIES LABELS unit SKIP_REGULAR_EXPRESSION "${CAIRN_GTEST_SKIPPED}")
endfunction()

cairn_add_test(test_geometry test_geometry.cpp cairn_base)
cairn_add_test(test_io test_io.cpp cairn_base)
cairn_add_test(test_submap_builder test_submap_builder.cpp cairn_base)
cairn_add_test(test_codec test_codec.cpp cairn_codec)
cairn_add_test(test_store test_store.cpp cairn_store cairn_codec)
cairn_add_test(test_sim test_sim.cpp cairn_sim)
cairn_add_test(test_sim_camera test_sim_camera.cpp cairn_sim)
cairn_add_test(test_eval test_eval.cpp cairn_eval nlohmann_json::nlohmann_json)
cairn_add_test(test_place test_place.cpp cairn_place cairn_codec)
cairn_add_test(test_pose_honesty test_pose_honesty.cpp cairn_place cairn_codec)
cairn_add_test(test_camera test_camera.cpp cairn_camera cairn_image ${OpenCV_LIBS})  # OpenCV: reads the 8-bit disparity ground truth
# Parity with PyTorch of the learned image descriptor (models/cairn-image.safetensors).
cairn_add_test(test_image_descriptor test_image_descriptor.cpp cairn_camera cairn_image nlohmann_json::nlohmann_json
               ${OpenCV_LIBS})
target_compile_definitions(test_image_descriptor PRIVATE CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
cairn_add_test(test_platform_sim test_platform_sim.cpp cairn_sim cairn_eval cairn_ingest)
cairn_add_test(test_place_learned test_place_learned.cpp cairn_ingest cairn_place cairn_codec)
target_compile_definitions(test_place_learned PRIVATE CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# Parity with PyTorch: weights and golden tensors from CAIRN_LEARNED_MODEL /
# CAIRN_LEARNED_GOLDEN, else models/ in the source tree.
cairn_add_test(test_learned test_learned.cpp cairn_learned)
target_compile_definitions(test_learned PRIVATE CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# Lossless latent blobs; the real round trip uses the same weights as test_learned.
cairn_add_test(test_latent_codec test_latent_codec.cpp cairn_codec)
target_compile_definitions(test_latent_codec PRIVATE CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# The crash test runs a real child process that ingests and is SIGKILLed.
add_executable(crash_ingest_child crash_ingest_child.cpp)
target_link_libraries(crash_ingest_child PRIVATE cairn_store cairn_codec)
cairn_add_test(test_store_crash test_store_crash.cpp cairn_store cairn_codec)
target_compile_definitions(test_store_crash PRIVATE CAIRN_CRASH_CHILD="$<TARGET_FILE:crash_ingest_child>")
add_dependencies(test_store_crash crash_ingest_child)

# End to end through the real tools (simulator -> map -> cairn-eval).
# Exit status 77 means skipped (no data); under CAIRN_REQUIRE_DATA=1 the script fails instead.
add_test(NAME e2e_place COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/e2e_place.sh
         $<TARGET_FILE_DIR:cairn-eval> ${CMAKE_SOURCE_DIR}/../shared/data)
set_tests_properties(e2e_place PROPERTIES LABELS e2e TIMEOUT ${CAIRN_T600} SKIP_RETURN_CODE 77)

# The benchmark suite on short drives (scripts/eval-suite.sh --quick, two combinations).
add_test(NAME e2e_suite COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/e2e_suite.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(e2e_suite PROPERTIES LABELS e2e TIMEOUT ${CAIRN_T600} SKIP_RETURN_CODE 77)

# training/train.py end to end on tiny data (CI does not train), checked by
# the C++ parity test against its own export.
add_test(NAME training_smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/training_smoke.sh ${CMAKE_BINARY_DIR})
set_tests_properties(training_smoke PROPERTIES LABELS e2e TIMEOUT ${CAIRN_T600})

# training/train_image.py on a tiny simulated town, then the C++ parity test
# against the weights and golden descriptor it exported (77: skipped, no data).
add_test(NAME train_image_smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/train_image_smoke.sh ${CMAKE_BINARY_DIR})
set_tests_properties(train_image_smoke PROPERTIES LABELS e2e TIMEOUT ${CAIRN_T300} SKIP_RETURN_CODE 77)

# tools/plot_eval.py on committed curve data (tests/data/): every figure is
# written and is a PNG. Exit status 77 means skipped (no matplotlib).
add_test(NAME plot_eval_smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/plot_eval_smoke.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(plot_eval_smoke PROPERTIES LABELS unit TIMEOUT ${CAIRN_T120} SKIP_RETURN_CODE 77)

# tools/camera_candidates.py (the camera rerank's candidates, from cairn-eval
# --dump-candidates) on a committed sample: its figures as worked out by hand.
add_test(NAME camera_candidates_smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/camera_candidates_smoke.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(camera_candidates_smoke PROPERTIES LABELS unit TIMEOUT ${CAIRN_T120})

# The Kubernetes base deploy/k8s, offline: kubernetes-models schemas, unknown
# keys, Cairn's rules, and proof that the validator rejects broken copies.
# Exit status 77 means skipped (no node, or npm packages not installable);
# CAIRN_REQUIRE_K8S=1 turns that into a failure.
add_test(NAME k8s_validate COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/k8s_validate.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(k8s_validate PROPERTIES LABELS unit TIMEOUT ${CAIRN_T300} SKIP_RETURN_CODE 77)

# Dependencies point one way (docs/ARCHITECTURE.md): no folder cycles, core/
# without gRPC or generated code, server/ and api/ without client/.
add_test(NAME layering COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.py ${CMAKE_SOURCE_DIR})
set_tests_properties(layering PROPERTIES LABELS unit)

# libFuzzer targets (tests/fuzz, clang + ASan/UBSan, own build in build-fuzz/)
# from the committed seed corpus, 15 s each; alone, since its clang build
# would starve the other tests. Exit 77: skipped (no clang). The RPC handler
# target needs the whole server built with sanitizers, so it runs in the
# sanitizer build's suite (scripts/test-sanitized.sh), which is that build.
if(CAIRN_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  add_test(NAME fuzz_smoke COMMAND ${CMAKE_SOURCE_DIR}/scripts/fuzz.sh 15)
  set_tests_properties(fuzz_smoke PROPERTIES ENVIRONMENT "CAIRN_SANITIZE_BUILD_DIR=${CMAKE_BINARY_DIR}")
else()
  add_test(NAME fuzz_smoke COMMAND ${CMAKE_SOURCE_DIR}/scripts/fuzz.sh 15 fuzz_draco fuzz_packed fuzz_latent fuzz_safetensors
                                   fuzz_cloud_files fuzz_requests fuzz_images)
endif()
set_tests_properties(fuzz_smoke PROPERTIES LABELS fuzz TIMEOUT ${CAIRN_T1500} SKIP_RETURN_CODE 77)

# The RPC handler fuzz target: the real service over an in-process channel
# (tests/fuzz/fuzz_handlers.cpp). Only in the clang sanitizer build, whose
# code carries libFuzzer's coverage hooks; scripts/fuzz.sh runs it.
if(CAIRN_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  add_executable(fuzz_handlers fuzz/fuzz_handlers.cpp)
  target_include_directories(fuzz_handlers PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(fuzz_handlers PRIVATE cairn_service)
  target_link_options(fuzz_handlers PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(fuzz_handlers PRIVATE CAIRN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endif()
