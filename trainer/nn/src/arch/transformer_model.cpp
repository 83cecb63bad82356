// The transformer behind the trainer's Model seam: transformer.h's layers, forward and backward,
// in float. The transformer attends every limb to every limb, so it ignores the graph.
#include <memory>

#include "amorph/nn/transformer.h"
#include "models.h"

namespace amorph::nn {

namespace {

struct TransformerViews final : ModelParams {
  TransformerParams<float> params;
};

class TransformerWs final : public ModelWorkspace {
 public:
  TransformerWs(const TransformerModel& model, int max_batch, int max_limbs)
      : ws(model, max_batch, max_limbs) {}
  float* input() override { return ws.input; }
  const float* output() const override { return ws.output; }
  float* dinput() override { return ws.dinput; }
  int tokens() const override { return ws.batch * ws.limbs; }
  size_t bytes() const override { return ws.bytes(); }
  TransformerWorkspace<float> ws;
};

const TransformerParams<float>& views(const ModelParams& p) {
  return static_cast<const TransformerViews&>(p).params;
}

class TransformerTrainModel final : public Model {
 public:
  explicit TransformerTrainModel(const NetworkConfig& config) : Model(make_model(config)) {}

  void init_reference(float* params, std::mt19937_64& rng) const override {
    nn::init_reference(params, layout(), rng);
  }
  std::unique_ptr<ModelParams> bind(float* base) const override {
    auto v = std::make_unique<TransformerViews>();
    v->params = bind_params(layout(), base);
    return v;
  }
  std::unique_ptr<ModelWorkspace> workspace(int max_batch, int max_limbs) const override {
    return std::make_unique<TransformerWs>(layout(), max_batch, max_limbs);
  }
  void forward(ModelWorkspace& ws, const ModelParams& params, const float* input, const int*,
               int B, int L) const override {
    transformer_forward(static_cast<TransformerWs&>(ws).ws, layout(), views(params), input, B, L);
  }
  void backward(float* dinput, const ModelParams* grads, ModelWorkspace& ws, const float* doutput,
                const ModelParams& params) const override {
    transformer_backward(dinput, grads ? &views(*grads) : nullptr,
                         static_cast<TransformerWs&>(ws).ws, doutput, layout(), views(params));
  }
  void import_policy(float* params, const Policy& policy) const override {
    nn::import_policy(params, layout(), policy);
  }
};

}  // namespace

std::unique_ptr<Model> make_transformer_model(const NetworkConfig& config) {
  return std::make_unique<TransformerTrainModel>(config);
}

}  // namespace amorph::nn
