# The embedded x86 host: Poisson encoding, rate decoding, channel packing,
# the epoch schedule that drives the emulated chip, and the host's timing and
# energy model.
sddpg_add_library(x86_host
  SOURCES encoder.cc decoder.cc channel.cc epoch.cc host_model.cc
  PUBLIC_DEPS sddpg_loihi::base sddpg_loihi::ir)
