# LiDAR and camera world simulator. Embree stays private: no public header
# includes it. Images are written with core's image codec (no OpenCV).
add_library(cairn_sim STATIC
  route.cpp
  platform.cpp
  world.cpp
  lidar.cpp
  camera.cpp
  camera_io.cpp
  session.cpp
  realism.cpp
)
target_include_directories(cairn_sim PUBLIC ${CMAKE_SOURCE_DIR}/tools)
target_link_libraries(cairn_sim PUBLIC cairn_base PRIVATE embree Threads::Threads cairn_image)
