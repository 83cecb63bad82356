// NerveNet behind the trainer's Model seam: nervenet.h's forward and backward, in float.
#include <memory>
#include <stdexcept>
#include <string>

#include "amorph/nn/nervenet.h"
#include "models.h"

namespace amorph::nn {

namespace {

struct NerveNetViews final : ModelParams {
  NerveNetParams<float> params;
};

class NerveNetWs final : public ModelWorkspace {
 public:
  NerveNetWs(const ModelLayout& layout, int max_batch, int max_limbs)
      : ws(layout, max_batch, max_limbs) {}
  float* input() override { return ws.input; }
  const float* output() const override { return ws.output; }
  float* dinput() override { return ws.dinput; }
  int tokens() const override { return ws.batch * ws.limbs; }
  size_t bytes() const override { return ws.bytes(); }
  NerveNetWorkspace<float> ws;
};

const NerveNetParams<float>& views(const ModelParams& p) {
  return static_cast<const NerveNetViews&>(p).params;
}

class NerveNetTrainModel final : public Model {
 public:
  explicit NerveNetTrainModel(const NetworkConfig& config) : Model(checked_layout(config)) {}

  void init_reference(float* params, std::mt19937_64& rng) const override {
    nervenet_init_reference(params, layout(), rng);
  }
  std::unique_ptr<ModelParams> bind(float* base) const override {
    auto v = std::make_unique<NerveNetViews>();
    v->params = bind_nervenet(layout(), base);
    return v;
  }
  std::unique_ptr<ModelWorkspace> workspace(int max_batch, int max_limbs) const override {
    return std::make_unique<NerveNetWs>(layout(), max_batch, max_limbs);
  }
  void forward(ModelWorkspace& ws, const ModelParams& params, const float* input,
               const int* parents, int B, int L) const override {
    nervenet_forward(static_cast<NerveNetWs&>(ws).ws, layout(), views(params), input, parents, B,
                     L);
  }
  void backward(float* dinput, const ModelParams* grads, ModelWorkspace& ws, const float* doutput,
                const ModelParams& params) const override {
    nervenet_backward(dinput, grads ? &views(*grads) : nullptr, static_cast<NerveNetWs&>(ws).ws,
                      doutput, layout(), views(params));
  }
  void import_policy(float* params, const Policy& policy) const override {
    const NerveNetConfig& ours = *config().as<NerveNetConfig>();
    const NerveNetConfig* theirs = policy.config().as<NerveNetConfig>();
    if (!theirs)
      throw std::invalid_argument(std::string("import_policy: the policy is ") +
                                  policy.config().architecture_name() + ", the model nervenet");
    if (theirs->graph != ours.graph || theirs->propagation_steps != ours.propagation_steps)
      throw std::invalid_argument("import_policy: the policy's NerveNet graph or steps differ");
    import_tensors(params, layout(), policy);
  }

 private:
  static ModelLayout checked_layout(const NetworkConfig& config) {
    if (config.output_scale == 0.0f)
      throw std::invalid_argument("bad network configuration: output_scale must be nonzero");
    return make_layout(config);
  }
};

}  // namespace

std::unique_ptr<Model> make_nervenet_model(const NetworkConfig& config) {
  return std::make_unique<NerveNetTrainModel>(config);
}

}  // namespace amorph::nn
