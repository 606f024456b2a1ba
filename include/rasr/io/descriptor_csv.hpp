#pragma once
// descriptor.csv: one pair's 422 descriptor values as the reference writes them, a name,value
// header then one row per column in descriptor order, values as Python's repr, CRLF line ends.
// rasr-descriptor and rasr-backbone --out both write it here, so the two are byte-identical.
#include <filesystem>
#include <string>

#include "rasr/descriptor.hpp"

namespace rasr::io {

std::string descriptor_csv(const descriptor::Descriptor& values);
void write_descriptor_csv(const std::filesystem::path& path, const descriptor::Descriptor& values);

}  // namespace rasr::io
