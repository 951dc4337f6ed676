# Evaluation metrics, PNG plots and JSON reports for benchmarks. libpng and
# nlohmann_json stay private: no public header includes them.
add_library(cairn_eval STATIC metrics.cpp plot.cpp report.cpp)
target_link_libraries(cairn_eval PUBLIC cairn_base PRIVATE PNG::PNG nlohmann_json::nlohmann_json)
