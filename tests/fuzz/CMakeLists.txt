# libFuzzer targets for every decoder that reads bytes from the network or
# from files. A project of its own, built with clang by scripts/fuzz.sh
# (-fsanitize=fuzzer,address,undefined): it compiles only the sources the
# decoders need, so PCL, gRPC and the store stay out.
cmake_minimum_required(VERSION 3.25)
project(cairn_fuzz CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
get_filename_component(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

find_package(Eigen3 3.3 REQUIRED CONFIG)
find_package(draco REQUIRED CONFIG)
find_package(Protobuf REQUIRED)
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

set(SAN -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_compile_options(-O1 -g ${SAN} -fsanitize=fuzzer-no-link)
add_link_options(${SAN})

# The generated messages (protoc directly: one file, no gRPC stubs needed).
set(GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${GEN})
add_custom_command(
  OUTPUT ${GEN}/cairn/v1/cairn.pb.cc ${GEN}/cairn/v1/cairn.pb.h
  COMMAND protobuf::protoc -I ${ROOT}/proto --cpp_out=${GEN} ${ROOT}/proto/cairn/v1/cairn.proto
  DEPENDS ${ROOT}/proto/cairn/v1/cairn.proto)

set(CORE ${ROOT}/core)
add_library(fuzz_core STATIC
  ${CORE}/common/crc32.cpp ${CORE}/geometry/point_cloud.cpp ${CORE}/geometry/pose.cpp ${CORE}/geometry/voxel.cpp
  ${CORE}/geometry/cloud_distance.cpp ${CORE}/geometry/kdtree.cpp ${CORE}/geometry/ground.cpp
  ${CORE}/map/types.cpp ${CORE}/map/platform.cpp ${CORE}/map/submap_builder.cpp ${CORE}/map/query_cloud.cpp ${CORE}/map/travel_yaw.cpp
  ${CORE}/io/kitti.cpp ${CORE}/io/pcd.cpp ${CORE}/io/ply.cpp ${CORE}/io/trajectory.cpp ${CORE}/io/text.cpp
  ${CORE}/learned/safetensors.cpp ${CORE}/learned/learned_model.cpp ${CORE}/learned/autoencoder.cpp
  ${CORE}/learned/retriever.cpp ${CORE}/learned/gemm.cpp
  ${CORE}/codec/draco_codec.cpp ${CORE}/codec/draco_layout.cpp ${CORE}/codec/latent_codec.cpp ${CORE}/codec/packed_codec.cpp
  ${ROOT}/api/convert.cpp ${GEN}/cairn/v1/cairn.pb.cc)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")  # as core/CMakeLists.txt: this file alone, after a CPU check
  set_source_files_properties(${CORE}/learned/gemm.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
endif()
target_include_directories(fuzz_core PUBLIC ${ROOT}/core ${ROOT} ${GEN})
target_link_libraries(fuzz_core PUBLIC Eigen3::Eigen draco::draco protobuf::libprotobuf PkgConfig::ZSTD)

# The camera path's decoders: image_codec (libjpeg, libpng) and the
# anchored-feature blob (lift.cpp, Eigen only). No OpenCV: image_features.cpp
# and camera_pose.cpp stay out.
add_library(fuzz_camera STATIC ${CORE}/camera/image_codec.cpp ${CORE}/camera/lift.cpp)
target_link_libraries(fuzz_camera PUBLIC fuzz_core PRIVATE JPEG::JPEG PNG::PNG)

foreach(t fuzz_draco fuzz_packed fuzz_latent fuzz_safetensors fuzz_cloud_files fuzz_requests fuzz_images)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE fuzz_core)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${t} PRIVATE CAIRN_SOURCE_DIR="${ROOT}")
endforeach()
target_link_libraries(fuzz_images PRIVATE fuzz_camera)

# The seed corpus writer (not a fuzz target).
add_executable(make_seeds make_seeds.cpp)
target_include_directories(make_seeds PRIVATE ${ROOT}/tests)
target_link_libraries(make_seeds PRIVATE fuzz_core fuzz_camera)
target_compile_definitions(make_seeds PRIVATE CAIRN_SOURCE_DIR="${ROOT}")
