# Dependencies of the runtime-only build (SDDPG_RUNTIME_ONLY=ON: base,
# loihi_model, ir, lnet_io, traces_io, x86_host, runtime and their tests).
# flatbuffers (the generated lnet_generated.h needs only its headers),
# nlohmann_json and GoogleTest's sources are header-only or sources here;
# Highway (the runtime's delivery kernels) is a library. Natively they are the usual Debian packages. Cross-compiling, the
# host's x86-64 packages cannot be linked, so:
#   - flatbuffers and nlohmann_json: their (architecture-independent) header
#     trees are linked into <build>/host_headers, the only host include
#     directory the cross compiler sees (never the whole /usr/include, whose
#     C library headers are the host's);
#   - flatc: the host program (it only writes C++ source);
#   - GoogleTest: built for the target from Debian's sources
#     (/usr/src/googletest, package googletest) in tests/;
#   - Highway: Debian's arm64 packages libhwy-dev and libhwy1, unpacked by
#     scripts/setup-arm64 into SDDPG_HWY_ROOT (their CMake package is
#     relocatable; it names only that tree's include/ and lib/). They are not
#     installed as multiarch packages: that would pull in libc6:arm64 at the
#     host's exact libc6 version, upgrading the host's C library; the cross
#     compiler brings its own arm64 C library in /usr/aarch64-linux-gnu.
if(NOT CMAKE_CROSSCOMPILING)
  find_package(FlatBuffers 2.0 REQUIRED CONFIG)
  find_package(nlohmann_json 3.11 REQUIRED CONFIG)
  find_package(hwy REQUIRED CONFIG)
  if(NOT TARGET flatbuffers::flatc)
    message(FATAL_ERROR "flatc not found: install the Debian package flatbuffers-compiler")
  endif()
  return()
endif()

set(SDDPG_HOST_INCLUDE_DIR /usr/include CACHE PATH
    "Where the host's flatbuffers/ and nlohmann/ header trees are (cross builds)")
set(host_headers ${CMAKE_BINARY_DIR}/host_headers)
file(MAKE_DIRECTORY ${host_headers})
foreach(tree flatbuffers nlohmann)
  if(NOT EXISTS ${SDDPG_HOST_INCLUDE_DIR}/${tree})
    message(FATAL_ERROR "${SDDPG_HOST_INCLUDE_DIR}/${tree} not found: install libflatbuffers-dev "
                        "and nlohmann-json3-dev (scripts/setup)")
  endif()
  file(CREATE_LINK ${SDDPG_HOST_INCLUDE_DIR}/${tree} ${host_headers}/${tree} SYMBOLIC)
endforeach()

add_library(flatbuffers::flatbuffers INTERFACE IMPORTED GLOBAL)
target_include_directories(flatbuffers::flatbuffers SYSTEM INTERFACE ${host_headers})
add_library(nlohmann_json::nlohmann_json INTERFACE IMPORTED GLOBAL)
target_include_directories(nlohmann_json::nlohmann_json SYSTEM INTERFACE ${host_headers})

find_program(SDDPG_HOST_FLATC flatc REQUIRED)
add_executable(flatbuffers::flatc IMPORTED GLOBAL)
set_target_properties(flatbuffers::flatc PROPERTIES IMPORTED_LOCATION ${SDDPG_HOST_FLATC})

set(SDDPG_HWY_ROOT "" CACHE PATH
    "Debian's libhwy-dev and libhwy1 for the target, unpacked (scripts/setup-arm64)")
if(NOT SDDPG_HWY_ROOT OR NOT EXISTS ${SDDPG_HWY_ROOT}/usr/include/hwy/highway.h)
  message(FATAL_ERROR "Highway for ${CMAKE_SYSTEM_PROCESSOR} not found at SDDPG_HWY_ROOT="
                      "'${SDDPG_HWY_ROOT}': scripts/setup-arm64 unpacks libhwy-dev:arm64 there")
endif()
file(GLOB hwy_config_dirs ${SDDPG_HWY_ROOT}/usr/lib/*/cmake/hwy)
find_package(hwy REQUIRED CONFIG PATHS ${hwy_config_dirs} NO_DEFAULT_PATH NO_CMAKE_FIND_ROOT_PATH)
