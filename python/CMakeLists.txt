# sddpg_loihi, the Python module over the same libraries as the CLIs, for the
# system Python 3.11 (Debian python3-dev, pybind11-dev, python3-numpy; pytest
# from python3-pytest). Built into build/python/sddpg_loihi, so that
#   PYTHONPATH=build/python /usr/bin/python3 -c "import sddpg_loihi"
# works, and installed by `cmake --install` into that interpreter's
# site-packages under the install prefix.

# The interpreter is named, not searched on PATH: a pyenv (or venv) python3
# first on PATH has another ABI and no Debian numpy.
set(SDDPG_PYTHON /usr/bin/python3 CACHE FILEPATH "Python interpreter the module is built for")
set(Python_EXECUTABLE ${SDDPG_PYTHON})
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.10 CONFIG)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "pybind11 not found: run scripts/setup (Debian pybind11-dev), or configure "
                      "with -DSDDPG_BUILD_PYTHON=OFF")
endif()

set(SDDPG_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/sddpg_loihi)
pybind11_add_module(sddpg_loihi_native MODULE
  module.cc errors.cc arrays.cc alloc_count.cc program.cc compile.cc emulator.cc controller.cc
  verify.cc)
set_target_properties(sddpg_loihi_native PROPERTIES OUTPUT_NAME _native
                      LIBRARY_OUTPUT_DIRECTORY ${SDDPG_PYTHON_PACKAGE_DIR})
target_compile_options(sddpg_loihi_native PRIVATE ${SDDPG_WARNINGS})
target_compile_definitions(sddpg_loihi_native PRIVATE SDDPG_VERSION="${PROJECT_VERSION}")
target_link_libraries(sddpg_loihi_native PRIVATE sddpg_loihi::runtime sddpg_loihi::compiler
                      sddpg_loihi::fidelity sddpg_loihi::formats)

# The pure-Python part, and the type stubs: one .pyi per binding file, joined
# into the package's __init__.pyi (module.pyi first: it holds the imports).
configure_file(sddpg_loihi/__init__.py ${SDDPG_PYTHON_PACKAGE_DIR}/__init__.py COPYONLY)
file(WRITE ${SDDPG_PYTHON_PACKAGE_DIR}/py.typed "")
set(stubs module.pyi program.pyi compile.pyi emulator.pyi controller.pyi verify.pyi)
set(stub_text "")
foreach(stub IN LISTS stubs)
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${stub} text)
  string(APPEND stub_text "# ---- ${stub}\n${text}\n")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stub})
endforeach()
file(WRITE ${SDDPG_PYTHON_PACKAGE_DIR}/__init__.pyi "${stub_text}")

# site-packages under the install prefix: the interpreter's own directory
# there when it has one (Debian: lib/python3.11/dist-packages under
# /usr/local), else lib/python3.X/site-packages (add it to PYTHONPATH).
execute_process(
  COMMAND ${Python_EXECUTABLE} -c
    "import os, site, sys; p = os.path.normpath(sys.argv[1]); d = [x for x in site.getsitepackages() if x.startswith(p + os.sep)]; print(os.path.relpath(d[0], p) if d else 'lib/python%d.%d/site-packages' % sys.version_info[:2])"
    ${CMAKE_INSTALL_PREFIX}
  OUTPUT_VARIABLE default_install_dir OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
set(SDDPG_PYTHON_INSTALL_DIR ${default_install_dir} CACHE STRING
    "Where cmake --install puts the sddpg_loihi package, relative to the install prefix")
install(TARGETS sddpg_loihi_native LIBRARY DESTINATION ${SDDPG_PYTHON_INSTALL_DIR}/sddpg_loihi)
install(FILES ${SDDPG_PYTHON_PACKAGE_DIR}/__init__.py ${SDDPG_PYTHON_PACKAGE_DIR}/__init__.pyi
              ${SDDPG_PYTHON_PACKAGE_DIR}/py.typed
        DESTINATION ${SDDPG_PYTHON_INSTALL_DIR}/sddpg_loihi)

# pytest, one CTest test per file so that ctest -j runs them in parallel.
# They find the CLIs and the reference data through the environment; with
# CI=true a missing prerequisite fails instead of skipping (tests/python/conftest.py).
if(SDDPG_BUILD_TESTS)
  file(GLOB python_tests CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/python/test_*.py)
  foreach(test_file IN LISTS python_tests)
    get_filename_component(test_name ${test_file} NAME_WE)
    add_test(NAME python.${test_name}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test_file})
    set_tests_properties(python.${test_name} PROPERTIES LABELS "python" TIMEOUT 600
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;SDDPG_BUILD_DIR=${CMAKE_BINARY_DIR};SDDPG_SOURCE_DIR=${CMAKE_SOURCE_DIR};SDDPG_REFERENCE_DIR=${SDDPG_REFERENCE_DIR};PYTHONDONTWRITEBYTECODE=1")
  endforeach()
endif()
