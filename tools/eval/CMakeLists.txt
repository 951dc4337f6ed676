# Evaluation metrics, robustness perturbations and the JSON report and curve
# data of benchmarks (tools/plot_eval.py draws the figures). nlohmann_json
# stays private: no public header includes it.
add_library(cairn_eval STATIC metrics.cpp perturb.cpp report.cpp)
target_include_directories(cairn_eval PUBLIC ${CMAKE_SOURCE_DIR}/tools)
target_link_libraries(cairn_eval PUBLIC cairn_base PRIVATE nlohmann_json::nlohmann_json)
