// Output files that appear complete or not at all (rasr/formats/atomic_file.hpp).
#include <catch2/catch.hpp>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "rasr/formats/atomic_file.hpp"

namespace fs = std::filesystem;

TEST_CASE("AtomicFile: nothing appears before commit, nothing is left after a failure") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_atomic_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  {
    rasr::formats::AtomicFile f(dir / "out.txt");
    f.write("partial");
    CHECK_FALSE(fs::exists(dir / "out.txt"));
  }  // destroyed without commit
  CHECK_FALSE(fs::exists(dir / "out.txt"));
  CHECK(fs::is_empty(dir));
  rasr::formats::write_file_atomically(dir / "out.txt", "old");
  {
    rasr::formats::AtomicFile f(dir / "out.txt");
    f.write("new content");
  }
  std::ifstream in(dir / "out.txt");
  std::string content;
  std::getline(in, content);
  CHECK(content == "old");
  rasr::formats::write_file_atomically(dir / "out.txt", "new");
  std::ifstream in2(dir / "out.txt");
  std::getline(in2, content);
  CHECK(content == "new");
  fs::remove_all(dir);
}

TEST_CASE("AtomicFile: unique temporaries, the final mode, symlinks replaced not followed") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_atomic2_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path target = dir / "out.txt";
  {
    // Two writers of one path at once: distinct temporaries in the target's folder.
    rasr::formats::AtomicFile a(target), b(target);
    CHECK(a.temporary() != b.temporary());
    CHECK(a.temporary().parent_path() == dir);
    CHECK_FALSE(fs::is_symlink(a.temporary()));
    a.write("from a");
    b.write("from b");
    a.commit();
    b.commit();
  }
  std::ifstream in(target);
  std::string content;
  std::getline(in, content);
  CHECK(content == "from b");
  // The target's mode survives a rewrite.
  fs::permissions(target, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  rasr::formats::write_file_atomically(target, "again");
  CHECK((fs::status(target).permissions() & fs::perms::all) ==
        (fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read));
  // A symlink at the target is replaced by the file; what it pointed to is untouched.
  const fs::path victim = dir / "victim.txt";
  rasr::formats::write_file_atomically(victim, "keep");
  fs::remove(target);
  fs::create_symlink(victim, target);
  rasr::formats::write_file_atomically(target, "new");
  CHECK_FALSE(fs::is_symlink(target));
  std::ifstream v(victim);
  std::getline(v, content);
  CHECK(content == "keep");
  // Nothing but the two files is left behind.
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  CHECK(entries == 2);
  fs::remove_all(dir);
}
