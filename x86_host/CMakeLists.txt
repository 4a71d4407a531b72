# The embedded x86 host (Poisson encoder, rate decoder, epoch schedule) arrives
# with issue 5.
