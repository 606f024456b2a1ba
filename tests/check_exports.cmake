# ctest script (BUILD_SHARED_LIBS builds): librasr_navigator.so exports rasr's API and nothing of
# what it holds privately. Every dynamic symbol it defines must be rasr's own (rasr::..., or the
# typeinfo/vtable of a rasr type); none may be LibTorch's, c10's, oneDNN's, OpenCV's, xtensor's,
# Eigen's, nlohmann-json's, fmt's or the standard library's template code, which would clash with
# a consumer's own copies. The front door's entry points must be there.
#   cmake -DLIBRARY=lib/librasr_navigator.so -DNM=nm -DCXXFILT=c++filt -P tests/check_exports.cmake
execute_process(COMMAND ${NM} -D --defined-only ${LIBRARY} RESULT_VARIABLE rc OUTPUT_VARIABLE mangled ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} -D ${LIBRARY} failed: ${err}")
endif()
set(mangled_file ${CMAKE_CURRENT_BINARY_DIR}/exports.txt)
file(WRITE ${mangled_file} "${mangled}")
execute_process(COMMAND ${CXXFILT} INPUT_FILE ${mangled_file} RESULT_VARIABLE rc OUTPUT_VARIABLE symbols)
file(REMOVE ${mangled_file})
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${CXXFILT} failed")
endif()
string(REPLACE "\n" ";" lines "${symbols}")
set(foreign)
set(count 0)
foreach(line IN LISTS lines)
  # "<address> <type> <name>"; the name may hold spaces (demangled).
  if(NOT line MATCHES "^[0-9a-f]+ [A-Za-z] (.+)$")
    continue()
  endif()
  set(name "${CMAKE_MATCH_1}")
  math(EXPR count "${count} + 1")
  if(name MATCHES "^((typeinfo|typeinfo name|vtable|VTT|guard variable|construction vtable) for )?rasr::")
    continue()
  endif()
  # The linker's own markers.
  if(name MATCHES "^(_init|_fini|_edata|_end|__bss_start)$")
    continue()
  endif()
  list(APPEND foreign "${name}")
endforeach()
list(LENGTH foreign foreign_count)
if(foreign_count GREATER 0)
  list(SUBLIST foreign 0 20 shown)
  string(REPLACE ";" "\n  " shown "${shown}")
  message(FATAL_ERROR "${LIBRARY} exports ${foreign_count} symbols that are not rasr's, e.g.:\n  ${shown}")
endif()
foreach(entry "rasr::Navigator::Navigator(rasr::NavigatorConfig)"
              "rasr::Navigator::navigate(rasr::ImageView const&, rasr::ImageView const&, rasr::NavigationTrace*) const"
              "rasr::resolve_navigator_config(" "rasr::navigate_frame(" "rasr::watch_folder(" "rasr::version()"
              "rasr::io::register_package_models_dir(char const*)" "rasr::backbone::Mast3r::load(")
  string(FIND "${symbols}" "${entry}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "${LIBRARY} does not export ${entry}")
  endif()
endforeach()
message(STATUS "${LIBRARY}: ${count} exported symbols, all rasr's")
