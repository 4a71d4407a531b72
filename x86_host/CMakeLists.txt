# The embedded x86 host: Poisson encoding, rate decoding, channel packing and
# the epoch schedule that drives the emulated chip.
sddpg_add_library(x86_host
  SOURCES encoder.cc decoder.cc channel.cc
  PUBLIC_DEPS sddpg_loihi::base)
