#!/usr/bin/env bash
# Installs the build tree into a scratch prefix, then configures, builds and
# runs tests/install_consumer against it with find_package(sddpg_loihi). The
# consumer links only sddpg_loihi::runtime; its link line must name no HDF5,
# libzip, file-reader (formats) or pickle code. Every check's failure fails
# the test (set -e, and the consumer's own exit code).
set -euo pipefail
build_dir=$1
source_dir=$2
scratch=$3
rm -rf "$scratch"
cmake --install "$build_dir" --prefix "$scratch/prefix" >/dev/null
cmake -S "$source_dir/tests/install_consumer" -B "$scratch/build" \
  -DCMAKE_PREFIX_PATH="$scratch/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$scratch/build" >/dev/null
link_line=$(cat "$scratch/build/CMakeFiles/consumer.dir/link.txt")
if grep -E -o "hdf5|libzip|sddpg_formats\b|sddpg_formats\.a|pickle" <<<"$link_line"; then
  echo "install consumer: the runtime target pulls file readers into its link line:" >&2
  echo "$link_line" >&2
  exit 1
fi
"$scratch/build/consumer"
test -x "$scratch/prefix/bin/sddpgc"
test -x "$scratch/prefix/bin/loihi-emu"
test -f "$scratch/prefix/include/sddpg/ir/lnet_generated.h"
echo "install consumer: runtime link line has no HDF5, libzip or pickle code"
