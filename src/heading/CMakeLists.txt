# The ridge heading baseline's fit and batch prediction, and its runs over feature tables
# (rasr/heading/ridge.hpp, files.hpp, tables.hpp): the only code that needs BLAS/LAPACK (xtensor-blas), kept here so
# that users of the header-only core and of rasr::io do not link them.
rasr_add_library(heading SOURCES ridge.cpp files.cpp tables.cpp PUBLIC rasr::io PRIVATE xtensor-blas)
