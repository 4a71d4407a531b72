// The integer network a compiled Program really holds, read back from its
// cores: for each weighted layer the synaptic weight from every source
// (network input or previous layer's neuron) to every neuron, the bias
// delivered by the layer's bias neurons, and each neuron's threshold mantissa
// and decays from its compartment profile.
//
// `sddpgc verify` dequantizes THIS, not a fresh compiler::Quantize of the
// checkpoint: a program that was compiled from other weights, with other
// options, or corrupted after compilation is then measured as it is, and
// the emulator-versus-dequantized figure isolates the chip arithmetic from
// whatever the program's integers are.
//
// Read-back rules (the compiler's lowering, formats/lnet.fbs):
//  - a compartment's role comes from its core's NeuronSlice (Neuron, the
//    InputRelay of a network input, or a Bias neuron of a layer);
//  - the weight from source compartment S to neuron N sums, over S's output
//    axons and the synapses of each target axon's list that land on N,
//    loihi::SynapticInput(weight, weight_exp) / 2^6 (integer units, one unit
//    adding 2^6 to q; a negative exponent rounds per synapse, as the engine
//    does by default), so the excitatory and inhibitory halves of a split
//    connection add up;
//  - input relays feed layer 0, neurons of layer k feed layer k + 1 (or
//    layer k itself: recurrent_weights, filled only when such synapses
//    exist), bias neurons of layer k add to its bias once per step of their
//    window.
#ifndef SDDPG_FIDELITY_PROGRAM_LAYERS_H_
#define SDDPG_FIDELITY_PROGRAM_LAYERS_H_

#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/ir/program.h"

namespace sddpg::fidelity {

// One QuantizedLayer per Program.layers entry, in the units of
// compiler::Quantize (so DequantizeModel and QuantizedReferenceExecutor take
// it unchanged); neuron_scale comes from the program's LayerQuantization.
// Runs ir::ValidateProgram first. Unimplemented, naming the layer and
// neuron, for what a SanModel cannot express: a neuron profile with a native
// bias, neurons of one layer with different decays, a connection that skips
// a layer or runs backwards, or a layer neuron without a compartment. InvalidArgument when the
// slices do not cover a layer's neurons exactly once.
StatusOr<std::vector<ir::QuantizedLayer>> ExtractQuantizedLayers(const ir::Program& program);

}  // namespace sddpg::fidelity

#endif  // SDDPG_FIDELITY_PROGRAM_LAYERS_H_
