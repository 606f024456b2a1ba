// rasr::StopSource and rasr::StopToken.
#include <catch2/catch.hpp>

#include <thread>

#include "rasr/stop_token.hpp"

TEST_CASE("stop token: shared state, default never stops, visible across threads") {
  rasr::StopToken none;
  CHECK_FALSE(none.stop_possible());
  CHECK_FALSE(none.stop_requested());
  rasr::StopSource source;
  const rasr::StopToken token = source.token(), copy = token;
  CHECK(token.stop_possible());
  CHECK_FALSE(copy.stop_requested());
  std::thread([&] { CHECK(source.request_stop()); }).join();
  CHECK(token.stop_requested());
  CHECK(copy.stop_requested());
  CHECK_FALSE(source.request_stop());
}
