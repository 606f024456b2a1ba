# Image decoding (OpenCV) and the reference's Pillow-compatible preprocessing; no LibTorch.
rasr_add_library(image SOURCES resample.cpp preprocess.cpp
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs fmt::fmt)
