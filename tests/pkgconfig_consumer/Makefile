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
