find_package(Catch2 2 REQUIRED)
add_library(rasr_catch_main STATIC catch_main.cpp)
target_link_libraries(rasr_catch_main PUBLIC Catch2::Catch2)

rasr_add_test(checkpoint LIBS rasr::io)
rasr_add_test(descriptor LIBS rasr::io Threads::Threads)
