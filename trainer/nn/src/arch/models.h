// Internal: each architecture's trainer Model (model.h), made by its arch/*.cpp; model.cpp's
// make_train_model visits the configuration to pick one.
#pragma once

#include <memory>

#include "amorph/nn/model.h"

namespace amorph::nn {

std::unique_ptr<Model> make_transformer_model(const NetworkConfig& config);
std::unique_ptr<Model> make_smp_model(const NetworkConfig& config);
std::unique_ptr<Model> make_nervenet_model(const NetworkConfig& config);

}  // namespace amorph::nn
