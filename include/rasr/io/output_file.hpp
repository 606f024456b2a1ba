#pragma once
// Every file rasr writes outside formats goes through io: the file kinds have their writers here
// (csv_writer.hpp for tables, config.hpp for the method's JSON, backbone_dump.hpp, descriptor_csv.hpp),
// and what is left (a report's text, a picture's encoded bytes, a run summary's JSON) through
// these. Each is written to a temporary name and renamed over the target (formats::AtomicFile),
// so a failed run never leaves a partial file or clobbers an older one.
#include <filesystem>
#include <string_view>

#include <nlohmann/json_fwd.hpp>

namespace rasr::io {

// Writes `bytes` (text or binary, as they are) to `path`. Throws rasr::IoError naming the file.
void write_file(const std::filesystem::path& path, std::string_view bytes);

// Writes `json` indented by two spaces, with a final newline (every JSON rasr writes).
void write_json_file(const std::filesystem::path& path, const nlohmann::json& json);

}  // namespace rasr::io
