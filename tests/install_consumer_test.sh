#!/usr/bin/env bash
# Installs the build tree into a scratch prefix, then configures, builds and
# runs tests/install_consumer against it with find_package(sddpg_loihi).
# Every step must succeed (exit code) and the consumer must print the
# hand-worked result; this script is the whole check (CTest reads only its
# exit code).
set -euo pipefail
build_dir=$1
source_dir=$2
scratch=$3
rm -rf "$scratch"
cmake --install "$build_dir" --prefix "$scratch/prefix" >/dev/null
cmake -S "$source_dir/tests/install_consumer" -B "$scratch/build" \
  -DCMAKE_PREFIX_PATH="$scratch/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$scratch/build" >/dev/null
consumer_status=0
consumer_output=$("$scratch/build/consumer" 2>&1) || consumer_status=$?
echo "$consumer_output"
if [ "$consumer_status" -ne 0 ]; then
  echo "install_consumer: the consumer exited $consumer_status" >&2
  exit 1
fi
if [ "$consumer_output" != "output spikes: 3" ]; then
  echo "install_consumer: expected exactly 'output spikes: 3' from the consumer" >&2
  exit 1
fi
for program in sddpgc loihi-emu nav-eval; do
  [ -x "$scratch/prefix/bin/$program" ] ||
    { echo "install_consumer: $program was not installed in bin/" >&2; exit 1; }
done
[ -f "$scratch/prefix/include/sddpg/formats/lnet_generated.h" ] ||
  { echo "install_consumer: the generated lnet header was not installed" >&2; exit 1; }
echo "install_consumer: ok"
