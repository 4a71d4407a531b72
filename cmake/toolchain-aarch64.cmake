# Cross build for arm64 (aarch64 Linux) with Debian 12's cross compiler
# (g++-aarch64-linux-gnu; scripts/setup-arm64 installs it and qemu-user):
#
#   cmake -S . -B build-arm64 -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake \
#         -DSDDPG_RUNTIME_ONLY=ON
#
# Libraries come from the cross sysroot only (/usr/aarch64-linux-gnu), never
# from the host's x86-64 /usr/lib; programs (flatc) from the host. Test and
# discovery runs go through qemu-user, so `ctest` in the build directory runs
# the arm64 binaries on this machine; -L makes qemu load the arm64 dynamic
# loader and libstdc++ from the sysroot.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(SDDPG_AARCH64_TRIPLE aarch64-linux-gnu)
set(SDDPG_AARCH64_SYSROOT /usr/${SDDPG_AARCH64_TRIPLE})

set(CMAKE_C_COMPILER ${SDDPG_AARCH64_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${SDDPG_AARCH64_TRIPLE}-g++)

set(CMAKE_FIND_ROOT_PATH ${SDDPG_AARCH64_SYSROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

find_program(SDDPG_QEMU_AARCH64 qemu-aarch64)
if(SDDPG_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${SDDPG_QEMU_AARCH64} -L ${SDDPG_AARCH64_SYSROOT})
endif()
