# The ridge heading baseline's fit and batch prediction: the only code that needs BLAS/LAPACK
# (xtensor-blas), kept here so that users of the header-only core do not link them.
rasr_add_library(heading SOURCES ridge_heading.cpp PRIVATE xtensor-blas)
