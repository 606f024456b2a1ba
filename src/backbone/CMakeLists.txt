# LibTorch MASt3R backbone. Torch stays PRIVATE: users include rasr/backbone.hpp without it.
rasr_add_library(backbone
  SOURCES model_config.cpp precision.cpp torch_checkpoint.cpp onednn.cpp mast3r.cpp
  PUBLIC rasr::io
  PRIVATE ${TORCH_LIBRARIES} DNNL::dnnl)
