# Finds what the Python module needs (python/CMakeLists.txt) and sets RASR_PYTHON_AVAILABLE.
# The interpreter is Debian's /usr/bin/python3 when present (the one python3-numpy and
# python3-pytest install into; a pyenv or other python3 earlier on PATH may lack them), unless
# Python3_EXECUTABLE is given.
set(RASR_PYTHON_AVAILABLE OFF)
if(DEFINED RASR_BUILD_PYTHON AND NOT RASR_BUILD_PYTHON)
  return()
endif()
# A sanitizer build (scripts/test.sh's build-asan) cannot load into an uninstrumented python3.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  message(STATUS "rasr: Python module off in a sanitizer build")
  return()
endif()
if(NOT Python3_EXECUTABLE)
  find_program(RASR_SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(RASR_SYSTEM_PYTHON3)
    # Cached only when rasr is the top-level project: a parent's FindPython3 stays its own.
    if(RASR_IS_TOP_LEVEL)
      set(Python3_EXECUTABLE ${RASR_SYSTEM_PYTHON3} CACHE FILEPATH "Python interpreter of the rasr module")
    else()
      set(Python3_EXECUTABLE ${RASR_SYSTEM_PYTHON3})
    endif()
  endif()
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module NumPy QUIET)
if(Python3_FOUND AND Python3_NumPy_FOUND)
  find_package(pybind11 CONFIG QUIET)
  if(pybind11_FOUND)
    set(RASR_PYTHON_AVAILABLE ON)
  else()
    message(STATUS "rasr: Python module off (pybind11 not found: apt-get install pybind11-dev)")
  endif()
else()
  message(STATUS "rasr: Python module off (Python 3 development files or NumPy not found: "
                 "apt-get install python3-dev python3-numpy)")
endif()
