#pragma once
// The ORB preprocessing options of the tools that extract image features,
// spelled once: cairn-vocab trains a vocabulary on features made this way and
// cairn-eval describes keyframes and queries with them; the two must agree.
#include <CLI/CLI.hpp>

#include <string>

#include "camera/camera.h"

namespace cairn::tools {

// --<prefix>max-features, --<prefix>blur-sigma, --<prefix>clahe, --<prefix>clahe-clip.
inline void AddImageFeatureOptions(CLI::App& app, ImageFeatureConfig& fc, const std::string& prefix,
                                   const std::string& applies_to) {
  app.add_option("--" + prefix + "max-features", fc.max_features, "ORB features per image" + applies_to)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--" + prefix + "blur-sigma", fc.blur_sigma_px, "Gaussian blur before ORB, px (0: none)" + applies_to)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--" + prefix + "clahe", fc.equalize, "CLAHE before ORB" + applies_to)->capture_default_str();
  app.add_option("--" + prefix + "clahe-clip", fc.clahe_clip, "CLAHE clip limit" + applies_to)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

}  // namespace cairn::tools
