# A consumer without CMake: builds examples/calibrate_pair.cpp with pkg-config's flags for rasr
# (tests/install_and_build_examples.cmake runs it with PKG_CONFIG_PATH at an installed rasr).
#   make -f tests/pkgconfig_consumer/Makefile SOURCE_DIR=. OUT=/tmp/x
SOURCE_DIR ?= ../..
OUT ?= .
CXX ?= g++
CXXFLAGS ?= -O2
RASR_CFLAGS := $(shell pkg-config --cflags rasr)
RASR_LIBS := $(shell pkg-config --libs rasr)

$(OUT)/calibrate_pair: $(SOURCE_DIR)/examples/calibrate_pair.cpp
	$(CXX) -std=c++17 $(CXXFLAGS) -Wall -Wextra -Wpedantic -Werror $(RASR_CFLAGS) -o $@ $< $(RASR_LIBS)

# A BUILD_SHARED_LIBS install's librasr_navigator.so through rasr-navigator.pc (not a default
# target: static installs have no such file). The run path is the package's, as a loader needs.
RASR_NAVIGATOR_CFLAGS = $(shell pkg-config --cflags rasr-navigator)
RASR_NAVIGATOR_LIBS = $(shell pkg-config --libs rasr-navigator)
RASR_NAVIGATOR_LIBDIR = $(shell pkg-config --variable=libdir rasr-navigator)

$(OUT)/navigate_pair: $(SOURCE_DIR)/examples/navigate_pair.cpp
	$(CXX) -std=c++17 $(CXXFLAGS) -Wall -Wextra -Wpedantic -Werror $(RASR_NAVIGATOR_CFLAGS) -o $@ $< \
	  $(RASR_NAVIGATOR_LIBS) -Wl,-rpath,$(RASR_NAVIGATOR_LIBDIR)
