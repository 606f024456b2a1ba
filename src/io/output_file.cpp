#include "rasr/io/output_file.hpp"

#include <nlohmann/json.hpp>

#include "rasr/formats/atomic_file.hpp"

namespace rasr::io {

void write_file(const std::filesystem::path& path, std::string_view bytes) { formats::write_file_atomically(path, bytes); }

void write_json_file(const std::filesystem::path& path, const nlohmann::json& json) { write_file(path, json.dump(2) + "\n"); }

}  // namespace rasr::io
