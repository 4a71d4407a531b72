#!/usr/bin/env bash
# Installs the build tree into a scratch prefix, then configures, builds and
# runs tests/install_consumer against it with find_package(sddpg_loihi).
set -euo pipefail
build_dir=$1
source_dir=$2
scratch=$3
rm -rf "$scratch"
cmake --install "$build_dir" --prefix "$scratch/prefix" >/dev/null
cmake -S "$source_dir/tests/install_consumer" -B "$scratch/build" \
  -DCMAKE_PREFIX_PATH="$scratch/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$scratch/build" >/dev/null
"$scratch/build/consumer"
test -x "$scratch/prefix/bin/sddpgc"
test -f "$scratch/prefix/include/sddpg/formats/lnet_generated.h"
