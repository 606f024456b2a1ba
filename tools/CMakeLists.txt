# Thin command-line tools; each one parses flags with CLI11 and calls the library.
rasr_add_tool(rasr-calibrate SOURCES calibrate.cpp LIBS rasr::io)
rasr_add_tool(rasr-backbone SOURCES backbone.cpp LIBS rasr::backbone)
