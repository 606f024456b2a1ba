#pragma once
// result.txt, the challenge's submission: one "heading distance" line per pair, in the test
// split's order, both values %.6f, LF line ends (the reference packager's format). Its writer is
// rasr::batch::calibrate_files (through append_result_line), its reader rasr-eval's.
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace rasr::io {

// A (heading, distance) pair: one result.txt line, or one ground-truth label.
struct Label {
  double heading_deg = 0;
  double distance_m = 0;
};

// One result line, without its line end, exactly as the reference packager writes it: the
// distance goes through its %.9f CSV form and the heading through %.6f before both are printed
// with %.6f.
std::string format_result_line(double heading_deg, double distance_m);

// Appends one line from the two values' %.6f texts (a hot writer formats each text once) and its
// line end. `out`: std::string, fmt::memory_buffer (push_back, append(first, last)).
template <class Buffer>
void append_result_line(Buffer& out, std::string_view heading6, std::string_view distance6) {
  out.append(heading6.data(), heading6.data() + heading6.size());
  out.push_back(' ');
  out.append(distance6.data(), distance6.data() + distance6.size());
  out.push_back('\n');
}

// Every line ended by a line end (a torn last line is refused, as by every table reader; a CR
// before it is allowed). Throws rasr::InputError naming the file and line of a line that is not
// two numbers or holds one that is not finite, and for an empty file; rasr::IoError when it
// cannot be read. Only a regular file is opened (formats/input_file.hpp).
std::vector<Label> load_result_txt(const std::filesystem::path& path);

}  // namespace rasr::io
