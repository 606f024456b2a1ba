// The Slurm recipe (scripts/slurm/) against real daemons: scripts/slurm/local-cluster.sh starts
// munged, slurmctld and slurmd on localhost; a 3-task extraction array and the dependent merge
// job (rasr-merge, then rasr-pairuav --stage heads,calibrate) run over the synthetic split, and
// the outcome must equal the single-process job. Where Slurm cannot run, this test fails and
// says why: it never stands in a fake.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "pairuav_split.hpp"
#include "build_paths.hpp"

using namespace pairuav_test;
using Catch::Contains;

namespace {

const fs::path kScripts = fs::path(RASR_SOURCE_DIR) / "scripts" / "slurm";

struct LocalCluster {
  fs::path dir, conf;
  std::string env;  // prefix for commands that talk to it
  bool started = false;
  explicit LocalCluster(const fs::path& d) : dir(d) {
    // A port of our own per run, so parallel or stale runs never meet.
    const std::string port = std::to_string(20000 + (::getpid() % 20000) / 2 * 2);
    env = "RASR_SLURM_PORT=" + port + " SLURM_CONF=" + q(dir / "slurm.conf") + " ";
    const int rc = run(env + "bash " + q(kScripts / "local-cluster.sh") + " start " + q(dir), dir.string() + ".start.log");
    INFO("local-cluster.sh start failed, so the Slurm recipe cannot be tested here:\n" << read(dir.string() + ".start.log"));
    REQUIRE(rc == 0);
    started = true;
  }
  ~LocalCluster() {
    run("bash " + q(kScripts / "local-cluster.sh") + " stop " + q(dir), dir.string() + ".stop.log");
    if (!std::getenv("RASR_KEEP_TEST_FILES")) {
      fs::remove_all(dir);
      fs::remove(dir.string() + ".start.log");
      fs::remove(dir.string() + ".stop.log");
    }
  }
};

}  // namespace

TEST_CASE("Slurm: a 3-task extraction array and the merge job equal the single-process job", "[pairuav][slurm]") {
  const SyntheticSplit s("rasr_test_pairuav_slurm");
  const fs::path single = s.root / "single", cluster_out = s.root / "cluster";
  int rc = run(s.pairuav(single), s.root / "single.log");
  INFO(read(s.root / "single.log"));
  REQUIRE(rc == 0);

  {
    INFO("the Slurm recipe cannot be tested: scripts/slurm/local-cluster.sh starts slurmd and slurmctld as root, "
         "and this test runs as uid "
         << ::geteuid());
    REQUIRE(::geteuid() == 0);
  }
  const LocalCluster cluster(s.root.string() + "_slurm");
  // The jobs run in the submitting folder (their logs land there) and find the tools by path.
  const std::string submit = "cd " + q(s.root) + " && " + cluster.env + "RASR_SLURM_WAIT=1 RASR_BIN_DIR=" + q(kBin) +
                             " bash " + q(kScripts / "submit.sh") + " 3 --data-root " + q(s.root) +
                             " --split test --models " + q(s.models) + " --image-size " + kImageSize + " --out " + q(cluster_out);
  rc = run(submit, s.root / "submit.log");
  std::string logs = read(s.root / "submit.log");
  for (const auto& e : fs::directory_iterator(s.root)) {
    if (e.path().extension() == ".log" && e.path().filename().string().rfind("rasr-", 0) == 0) {
      logs += "\n--- " + e.path().filename().string() + "\n" + read(e.path());
    }
  }
  INFO(logs);
  REQUIRE(rc == 0);

  // Three shards, each a scene-keeping piece of the split, merged back.
  for (int i = 0; i < 3; ++i) {
    const auto shard = nlohmann::json::parse(read(cluster_out / "shards" / ("summary_" + std::to_string(i) + ".json")));
    CHECK(shard["total_pairs"] == s.pairs);
    CHECK(shard["stages"]["extract"]["ran"] == true);
  }
  CHECK(data_lines(cluster_out / "shards" / "features_0.csv") + data_lines(cluster_out / "shards" / "features_1.csv") +
            data_lines(cluster_out / "shards" / "features_2.csv") ==
        s.pairs);
  // The merged tables are the single-process tables (bytes; only the timing cell may differ).
  CHECK(without_timing(cluster_out / "features.csv") == without_timing(single / "features.csv"));
  CHECK(read(cluster_out / "heading_predictions.csv") == read(single / "heading_predictions.csv"));
  CHECK(read(cluster_out / "result.txt") == read(single / "result.txt"));
  CHECK(read(cluster_out / "result.zip") == read(single / "result.zip"));
  const auto summary = nlohmann::json::parse(read(cluster_out / "summary.json"));
  CHECK(summary["rows"] == s.pairs);
  CHECK(summary["self_pairs"] == s.self_pairs);
  CHECK(summary["invalid_rows"] == 0);
}
