# LibTorch MASt3R backbone. Torch and oneDNN stay PRIVATE: users include rasr/backbone.hpp without them.
rasr_add_library(backbone
  SOURCES model_config.cpp precision.cpp torch_checkpoint.cpp onednn.cpp winograd.cpp upsample.cpp attention.cpp mast3r.cpp runtime.cpp profile.cpp weight_memory.cpp
  PUBLIC rasr::formats rasr::io
  PRIVATE ${TORCH_LIBRARIES} DNNL::dnnl OpenMP::OpenMP_CXX)
