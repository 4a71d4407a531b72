#include "sddpg/runtime/synthetic_cli.h"

#include <cstdio>

#include "sddpg/formats/lnet.h"
#include "sddpg/loihi_model/chip.h"

namespace sddpg::runtime {

CLI::App* AddSyntheticCommand(CLI::App& app, SyntheticArgs* args) {
  CLI::App* cmd = app.add_subcommand(
      "synthetic",
      "Write a synthetic program of whole chips for scaling runs: 24 input relays, then one "
      "layer per core (128 cores a chip, the chips in order), each neuron reaching "
      "--synapses-per-list random neurons of the next layer, a voltage bias that keeps about "
      "10 % of the neurons firing per step (at the defaults), and 2 outputs, so that "
      "`loihi-emu run --states` drives it like the SDDPG actor.");
  cmd->add_option("-o,--output", args->output, "The program to write (.lnet)")->required();
  cmd->add_option("--chips", args->shape.chips, "Chips (e.g. 8, 32 or 64)")
      ->check(CLI::Range(1, 65535))
      ->capture_default_str();
  cmd->add_option("--neurons-per-core", args->shape.neurons_per_core,
                  "Neurons (compartments) of each layer core")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  cmd->add_option("--synapses-per-list", args->shape.synapses_per_list,
                  "Targets each neuron reaches in the next layer")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  cmd->add_option("--bias-mant", args->shape.bias_mant,
                  "Layer neurons' voltage bias mantissa (sets the activity)")
      ->check(CLI::Range(0, 4095))
      ->capture_default_str();
  cmd->add_option("--seed", args->shape.seed, "Generator seed")->capture_default_str();
  cmd->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
  return cmd;
}

Status RunSynthetic(const SyntheticArgs& args) {
  ASSIGN_OR_RETURN(const ir::Program program, MakeSyntheticProgram(MultiChipSpec(args.shape)));
  RETURN_IF_ERROR(formats::WriteProgramFile(args.output, program));
  if (!args.quiet) {
    std::uint64_t compartments = 0, synapses = 0;
    for (const auto& c : program.cores) {
      compartments += c->num_compartments;
      synapses += c->synapses.size();
    }
    std::printf(
        "synthetic program: %u chip(s), %zu cores, %llu compartments, %llu synapses, "
        "epoch %u steps -> %s\n",
        static_cast<unsigned>(program.geometry->num_chips), program.cores.size(),
        static_cast<unsigned long long>(compartments), static_cast<unsigned long long>(synapses),
        program.schedule->epoch_length, args.output.c_str());
  }
  return OkStatus();
}

}  // namespace sddpg::runtime
