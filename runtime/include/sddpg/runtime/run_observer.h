// An optional observer of a Controller's inferences, step by step: how tools
// collect what the run report alone does not keep (spike rasters, the
// per-step critical path) without the engine knowing about it.
//
// Like TFLite Micro's profiler, it is a pointer that defaults to null
// (Controller::set_observer): when none is set, a step costs one untaken
// branch. An observer must not allocate in AfterStep (it is called inside
// the epoch loop, where nothing allocates); it sizes its buffers when it is
// made and stops recording when they are full.
#ifndef SDDPG_RUNTIME_RUN_OBSERVER_H_
#define SDDPG_RUNTIME_RUN_OBSERVER_H_

#include <cstdint>
#include <span>

#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/timing_model.h"

namespace sddpg::runtime {

struct ActResult;

class RunObserver {
 public:
  virtual ~RunObserver() = default;
  // Before the first step of an inference. `input_spikes` holds T x inputs
  // values (0/1, step-major): what the host sends in the input window.
  virtual void BeginInference(const Engine& engine, std::span<const std::uint8_t> input_spikes) = 0;
  // After every Step() of the inference's epoch. `timing` is the timing
  // model's record of that step, or null with TimingMode::kFunctional.
  virtual void AfterStep(const Engine& engine, const StepTiming* timing) = 0;
  // After the epoch, with the inference's result (energy, time, counts).
  virtual void EndInference(const Engine& engine, const ActResult& result) = 0;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_RUN_OBSERVER_H_
