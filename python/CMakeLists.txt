# The `rasr` Python module: a pybind11 extension (_rasr) inside a small pure-Python package
# (python/rasr: exception classes, docstrings, where the bundled models are). The build tree holds
# an importable copy in build/python (PYTHONPATH=build/python); `cmake --install` puts the package
# in the prefix's Python folder, from where it finds the bundled models under the same prefix.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(pybind11 CONFIG REQUIRED)

# Where the package goes under the install prefix: the interpreter's site folder relative to its
# own prefix (Debian: lib/python3/dist-packages; a venv: lib/python3.X/site-packages).
if(NOT RASR_PYTHON_INSTALL_DIR)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import sys; print(sys.prefix)"
    OUTPUT_VARIABLE rasr_python_prefix OUTPUT_STRIP_TRAILING_WHITESPACE)
  file(RELATIVE_PATH rasr_python_site "${rasr_python_prefix}" "${Python3_SITEARCH}")
  set(RASR_PYTHON_INSTALL_DIR ${rasr_python_site} CACHE STRING
    "Install folder of the rasr Python package, relative to the prefix")
endif()

set(rasr_python_sources
  src/module.cpp src/calibration.cpp src/heads.cpp src/checkpoint.cpp src/descriptor.cpp src/fit.cpp)
set(rasr_python_libs rasr::io rasr::fit Threads::Threads)
if(TARGET rasr::navigator)
  list(APPEND rasr_python_sources src/navigator.cpp)
  list(APPEND rasr_python_libs rasr::navigator)
endif()
# NO_EXTRAS: no LTO (links of the big static components stay quick on CI's 2 cores).
pybind11_add_module(rasr_python MODULE NO_EXTRAS ${rasr_python_sources})
target_link_libraries(rasr_python PRIVATE ${rasr_python_libs})
target_compile_options(rasr_python PRIVATE -Wall -Wextra)
if(TARGET rasr::navigator)
  target_compile_definitions(rasr_python PRIVATE RASR_PYTHON_NAVIGATOR=1)
endif()
set(rasr_python_build_dir ${PROJECT_BINARY_DIR}/python/rasr)
set_target_properties(rasr_python PROPERTIES OUTPUT_NAME _rasr LIBRARY_OUTPUT_DIRECTORY ${rasr_python_build_dir})

# The pure-Python part, copied (re-copied when it changes), and _layout.py: the models folder
# relative to the package, in the build tree and once installed.
file(GLOB rasr_python_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rasr/*.py)
foreach(f IN LISTS rasr_python_files)
  get_filename_component(name ${f} NAME)
  configure_file(${f} ${rasr_python_build_dir}/${name} COPYONLY)
endforeach()
file(RELATIVE_PATH RASR_PYTHON_MODELS_RELATIVE ${rasr_python_build_dir} ${PROJECT_BINARY_DIR}/share/rasr/models)
configure_file(_layout.py.in ${rasr_python_build_dir}/_layout.py @ONLY)
file(RELATIVE_PATH RASR_PYTHON_MODELS_RELATIVE /prefix/${RASR_PYTHON_INSTALL_DIR}/rasr /prefix/${RASR_MODELS_INSTALL_DIR})
configure_file(_layout.py.in ${PROJECT_BINARY_DIR}/python-install/_layout.py @ONLY)

install(TARGETS rasr_python LIBRARY DESTINATION ${RASR_PYTHON_INSTALL_DIR}/rasr)
install(FILES ${rasr_python_files} ${PROJECT_BINARY_DIR}/python-install/_layout.py
  DESTINATION ${RASR_PYTHON_INSTALL_DIR}/rasr)

# The pytest suite, from ctest: the build tree's package, the test data, the tools.
if(RASR_BUILD_TESTS)
  add_test(NAME python_pytest
    COMMAND ${CMAKE_COMMAND} -E env
      PYTHONPATH=${PROJECT_BINARY_DIR}/python PYTHONDONTWRITEBYTECODE=1
      RASR_TEST_DATA=${PROJECT_SOURCE_DIR}/tests/data
      RASR_SOURCE_DIR=${PROJECT_SOURCE_DIR}
      RASR_BUILD_DIR=${PROJECT_BINARY_DIR}
      RASR_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
      ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_pytest PROPERTIES TIMEOUT 900)
endif()
