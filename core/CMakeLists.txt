# Each heavy dependency lives in its own small library so that only its few
# translation units pay for its headers.

# Geometry, domain types and file readers: Eigen only.
add_library(cairn_base STATIC
  common/allocator.cpp
  common/crc32.cpp
  geometry/point_cloud.cpp
  geometry/pose.cpp
  geometry/voxel.cpp
  geometry/cloud_distance.cpp
  geometry/kdtree.cpp
  geometry/radius_grid.cpp
  geometry/ground.cpp
  map/types.cpp
  map/platform.cpp
  map/submap_builder.cpp
  map/query_cloud.cpp
  map/travel_yaw.cpp
  io/kitti.cpp
  io/pcd.cpp
  io/ply.cpp
  io/trajectory.cpp
  io/text.cpp
)
target_include_directories(cairn_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cairn_base PUBLIC Eigen3::Eigen)

# Learned codec and retrieval descriptor (inference of training/cairn_learned):
# Eigen only, so the thin client can link it without cairn_base.
add_library(cairn_learned STATIC
  learned/safetensors.cpp
  learned/learned_model.cpp
  learned/autoencoder.cpp
  learned/retriever.cpp
  learned/gemm.cpp
)
# Only this file is built for AVX2 + FMA; it runs after a CPU check (gemm.h).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(learned/gemm.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
endif()
target_include_directories(cairn_learned PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cairn_learned PUBLIC Eigen3::Eigen)

# Codecs: Draco geometry, the learned latent (keys + codes) losslessly, and
# packed scans (zstd) for queries that must decode fast.
add_library(cairn_codec STATIC codec/draco_codec.cpp codec/draco_layout.cpp codec/latent_codec.cpp
                               codec/packed_codec.cpp)
target_link_libraries(cairn_codec PUBLIC cairn_base cairn_learned PRIVATE draco::draco PkgConfig::ZSTD)

# Embedded map store (SQLite). Knows blobs, not algorithms.
# PostgreSQL (libpqxx) lives in one translation unit, postgres_store.cpp.
add_library(cairn_store STATIC store/sqlite_store.cpp store/postgres_store.cpp store/open_store.cpp store/copy_map.cpp)
target_link_libraries(cairn_store PUBLIC cairn_base PRIVATE SQLite::SQLite3 PkgConfig::PQXX)

# JPEG and PNG in memory (libjpeg-turbo, libpng): the server and the
# simulator decode and write images without OpenCV's imgcodecs.
add_library(cairn_image STATIC camera/image_codec.cpp)
target_include_directories(cairn_image PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cairn_image PRIVATE JPEG::JPEG PNG::PNG)

# Camera images: ORB features, lifting to 3D, the visual vocabulary, the
# learned image descriptor and PnP.
# OpenCV's headers stay in image_features.cpp and camera_pose.cpp.
add_library(cairn_camera STATIC camera/image_features.cpp camera/lift.cpp camera/vocabulary.cpp camera/camera_pose.cpp
            camera/image_descriptor.cpp)
target_link_libraries(cairn_camera PUBLIC cairn_base PRIVATE cairn_image cairn_learned opencv_core opencv_imgproc
                      opencv_features2d opencv_calib3d)
target_include_directories(cairn_camera SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

# Place recognition: Scan Context (Eigen), FPFH (PCL, one TU), HNSW index,
# spectral verification, registration, and the query pipeline.
add_library(cairn_place STATIC
  descriptors/scan_context.cpp
  descriptors/fpfh.cpp
  descriptors/sparse_fpfh.cpp
  descriptors/keypoints.cpp
  descriptors/local_features.cpp
  index/descriptor_index.cpp
  index/inverted_index.cpp
  rerank/spectral.cpp
  registration/umeyama.cpp
  registration/gicp.cpp
  registration/gicp_blob.cpp
  localize/place_map.cpp
  localize/localizer.cpp
  localize/stream_check.cpp
  localize/camera_localizer.cpp
)
target_link_libraries(cairn_place PUBLIC cairn_base cairn_learned cairn_codec cairn_camera PRIVATE ${PCL_LIBRARIES})
target_include_directories(cairn_place SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(cairn_place PRIVATE ${PCL_DEFINITIONS})

# Ingest pipeline pieces shared by tools and the server: builder -> codec -> store record.
add_library(cairn_ingest STATIC ingest/ingest.cpp)
target_link_libraries(cairn_ingest PUBLIC cairn_codec cairn_store cairn_place)
# The sanitizer build leaves hnswlib's code uninstrumented by ASan: its SSE
# prefetch reads 4 bytes past a link list (tests/sanitizer/asan-ignore.txt).
if(CAIRN_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  set_source_files_properties(index/descriptor_index.cpp PROPERTIES COMPILE_OPTIONS
                              "-fsanitize-ignorelist=${CMAKE_SOURCE_DIR}/tests/sanitizer/asan-ignore.txt")
endif()
