cmake_minimum_required(VERSION 3.25)
project(cairn VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
# -g1 keeps backtraces usable at a fraction of full debug info's compile cost.
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(CAIRN_BUILD_TESTS "Build tests" ON)
option(CAIRN_BUILD_BENCH "Build benchmarks" ON)
# The sanitizer build (scripts/test-sanitized.sh): everything, tests and the
# servers they start included, under AddressSanitizer and UBSan (an error
# aborts). With clang the code also carries libFuzzer's coverage hooks, so
# the RPC handler fuzz target (tests/fuzz/fuzz_handlers.cpp) builds here.
option(CAIRN_SANITIZE "Build with -fsanitize=address,undefined" OFF)
# Tests' time limits scale with it: instrumented code runs 2-4x slower.
set(CAIRN_TIMEOUT_SCALE 1)
if(CAIRN_SANITIZE)
  set(CAIRN_TIMEOUT_SCALE 4)
  set(CAIRN_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_compile_options(${CAIRN_SAN_FLAGS})
  add_link_options(${CAIRN_SAN_FLAGS})
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    add_compile_options(-fsanitize=fuzzer-no-link)
  endif()
endif()

find_package(Eigen3 3.3 REQUIRED CONFIG)
find_package(draco REQUIRED CONFIG)
find_package(SQLite3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PQXX REQUIRED IMPORTED_TARGET libpqxx)  # the PostgreSQL store
pkg_check_modules(JWT REQUIRED IMPORTED_TARGET libjwt)    # bearer tokens (server/auth.cpp)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)  # the packed scan codec
find_package(embree 3 REQUIRED CONFIG)
find_package(CLI11 REQUIRED CONFIG)
find_package(nlohmann_json REQUIRED CONFIG)
find_package(Threads REQUIRED)
# PCL is used for FPFH only; without this it drags in ~48 VTK targets.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK TRUE)
find_package(PCL 1.13 REQUIRED COMPONENTS common features search kdtree)
# Camera path: features2d and calib3d in two translation units of core/camera;
# imgcodecs only in tests and benchmarks (images are coded with libjpeg/libpng).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
# The gRPC API, server and thin client (proto/, server/, client/).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(spdlog REQUIRED CONFIG)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

add_subdirectory(core)
add_subdirectory(tools)
add_subdirectory(proto)
add_subdirectory(api)
add_subdirectory(client)
add_subdirectory(server)
# Test support (the real server as a child process): tests and bench_service.
add_subdirectory(tests/support)

if(CAIRN_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
  add_subdirectory(tests/server)
endif()
if(CAIRN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
