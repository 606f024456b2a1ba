#pragma once
// What a reader that keeps a file open across a long read (a checkpoint's tensors read one by
// one) checks at the end: the file's size, modification time and inode, taken when it was
// opened. A file truncated or written to meanwhile is refused (what was read may mix two
// versions); one replaced by a rename or deleted is still the file being read, and passes.
#include <sys/stat.h>

#include <cstdio>
#include <string>

namespace rasr::formats {

class FileIdentity {
 public:
  FileIdentity() = default;
  // fstat of `file` (open, not owned); `name` is the path for messages. Throws rasr::IoError.
  FileIdentity(std::FILE* file, std::string name);
  // Throws rasr::FormatError "<name>: the file changed while it was being read (...)".
  void require_unchanged() const;

 private:
  std::FILE* file_ = nullptr;
  std::string name_;
  struct stat opened_ {};
};

}  // namespace rasr::formats
