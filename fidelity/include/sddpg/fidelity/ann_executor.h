// The deep (non-spiking) DDPG actor in float32 with Eigen: the baseline the
// paper ran on CPU and GPU (Table II) and the source of DNN-to-SNN
// conversion. One inference at a time (Run) or a batch (RunBatch).
#ifndef SDDPG_FIDELITY_ANN_EXECUTOR_H_
#define SDDPG_FIDELITY_ANN_EXECUTOR_H_

#include <memory>
#include <span>

#include "sddpg/base/status.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::fidelity {

class AnnExecutor {
 public:
  static StatusOr<AnnExecutor> Create(const ir::AnnModel& model);
  AnnExecutor(AnnExecutor&&) noexcept;
  AnnExecutor& operator=(AnnExecutor&&) noexcept;
  ~AnnExecutor();

  int num_inputs() const;
  int num_outputs() const;
  // `input` has num_inputs() values; `output` receives num_outputs().
  Status Run(std::span<const float> input, std::span<float> output);
  // `inputs` is batch x num_inputs (row-major); `outputs` batch x num_outputs.
  Status RunBatch(std::span<const float> inputs, int batch, std::span<float> outputs);

 private:
  struct State;
  explicit AnnExecutor(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace sddpg::fidelity

#endif  // SDDPG_FIDELITY_ANN_EXECUTOR_H_
