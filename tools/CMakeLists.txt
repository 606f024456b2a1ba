# Thin command-line tools; each one parses flags with CLI11 and calls the library.
