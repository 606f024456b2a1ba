// rasr::formats::Sha256 against the FIPS 180-4 example vectors, fed whole and in uneven pieces,
// and sha256_file against the digest of the same bytes.
#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <string>

#include "rasr/error.hpp"
#include "rasr/formats/sha256.hpp"

using rasr::formats::sha256_hex;

TEST_CASE("sha256: the FIPS 180-4 examples", "[sha256]") {
  CHECK(sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK(sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  // 56 bytes: the length no longer fits the first block, padding takes a second.
  CHECK(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  CHECK(sha256_hex(std::string(1000000, 'a')) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST_CASE("sha256: streamed in pieces equals whole; files", "[sha256]") {
  std::string text;
  for (int i = 0; i < 3000; ++i) text += static_cast<char>((i * 131 + 7) % 256);
  const std::string whole = sha256_hex(text);
  for (std::size_t piece : {1u, 3u, 63u, 64u, 65u, 1000u}) {
    rasr::formats::Sha256 h;
    for (std::size_t at = 0; at < text.size(); at += piece) h.update(std::string_view(text).substr(at, piece));
    CHECK(h.hex() == whole);
  }
  const auto dir = rasr_test::scratch_dir("sha256");
  rasr_test::write(dir / "bytes.bin", text);
  CHECK(rasr::formats::sha256_file(dir / "bytes.bin") == whole);
  CHECK_THROWS_AS(rasr::formats::sha256_file(dir / "absent.bin"), rasr::IoError);
  std::filesystem::remove_all(dir);
}
