// The campaign runner (issue 15), as users run it: flowindi_campaign on campaign files.
//  * The one-process lockstep runner flies the same flight as the distributed lockstep
//    pipeline (flowindi_launch flight: simulator, vision, estimator, controller, recorder and
//    console as separate processes over DDS): the same truth, row for row and bit for bit, and
//    the same report figures.
//  * A small campaign over ten seeds of two scenarios lands in the share of runs it must.
//  * A campaign interrupted with Ctrl-C keeps its finished runs and resumes without flying them
//    again.
//  * A bad campaign file is refused with its file, line and column, exit status 2.
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace flowindi::testing {
namespace {

std::string ScenarioField(const std::string& scenario, const std::string& field) {
  std::ifstream in(SourceDir() + "/deploy/config/scenarios/" + scenario + ".pbtxt");
  const std::regex pattern("^\\s*" + field + ": \"?([^\"]*)\"?");
  std::smatch match;
  for (std::string line; std::getline(in, line);) {
    if (std::regex_search(line, match, pattern)) return match[1];
  }
  return "";
}

// The data rows of a truth log, a frame the simulator sent again (frame 0) once.
std::vector<std::string> TruthRows(const std::string& path) {
  std::vector<std::string> rows;
  std::istringstream in(ReadFile(path));
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#' || line.rfind("stamp_ns", 0) == 0 ||
        (!rows.empty() && rows.back() == line)) {
      continue;
    }
    rows.push_back(line);
  }
  return rows;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// The value of `column` in the CSV row whose first cell is `run`.
double CsvNumber(const std::string& csv, const std::string& run, const std::string& column) {
  const std::vector<std::string> lines = Lines(csv);
  if (lines.empty()) return std::nan("");
  std::vector<std::string> header;
  std::stringstream h(lines[0]);
  for (std::string cell; std::getline(h, cell, ',');) header.push_back(cell);
  const auto at = std::find(header.begin(), header.end(), column);
  if (at == header.end()) return std::nan("");
  for (const std::string& line : lines) {
    if (line.rfind(run + ",", 0) != 0) continue;
    std::vector<std::string> cells;
    std::stringstream s(line);
    for (std::string cell; std::getline(s, cell, ',');) cells.push_back(cell);
    const auto index = static_cast<std::size_t>(at - header.begin());
    return index < cells.size() && !cells[index].empty() ? std::stod(cells[index]) : std::nan("");
  }
  return std::nan("");
}

class LockstepEquivalence : public ::testing::TestWithParam<std::string> {};

TEST_P(LockstepEquivalence, TheOneProcessRunnerFliesTheDistributedFlightBitForBit) {
  const std::string scenario = GetParam();
  const std::string seed = ScenarioField(scenario, "seed");
  ASSERT_FALSE(seed.empty());
  TempDir dir("campaign_equivalence_" + scenario);
  // GIVEN the scenario flown through the whole distributed pipeline, in lockstep
  const std::string out = dir.path() + "/distributed";
  const std::string vision = ScenarioField(scenario, "vision");
  const auto distributed = RunCommand(
      Binary("flowindi_launch"),
      {"flight", "--output", out, "--vehicle", UniqueVehicle("ce"), "--domain",
       std::to_string(UniqueDomain()), "--set", "scenario=" + scenario, "--set",
       "controller=" + ScenarioField(scenario, "controller"), "--set",
       "vision=" + (vision.empty() ? std::string("vision.pbtxt") : vision), "--set",
       "mission=" + SourceDir() + "/deploy/missions/" + ScenarioField(scenario, "mission")},
      900);
  ASSERT_EQ(distributed.exit_status, 0) << distributed.err;
  // AND the same scenario, configs and seed flown by the campaign runner, one run
  const std::string campaign = dir.WriteFile(
      "one.pbtxt", "scenario: \"" + scenario + "\"\nseeds: 1\nfirst_seed: " + seed + "\n");
  const std::string run = scenario + "/own/nominal/" + seed;
  const std::string truth = dir.path() + "/campaign_truth.csv";
  const auto one =
      RunCommand(Binary("flowindi_campaign"), {campaign, "--run", run, "--truth-log", truth}, 300);
  ASSERT_EQ(one.exit_status, 0) << one.out << one.err;
  const auto full = RunCommand(Binary("flowindi_campaign"),
                               {campaign, "--out", dir.path() + "/campaign", "--no-plots"}, 300);
  ASSERT_EQ(full.exit_status, 0) << full.err;

  // THEN the truth is the same, frame for frame, to the last bit, up to the end of the
  // distributed log (the launcher stops its simulator when the mission is done, so that log
  // ends a little after touchdown, its last row possibly cut short)
  const std::vector<std::string> a = TruthRows(out + "/truth.csv");
  const std::vector<std::string> b = TruthRows(truth);
  ASSERT_GT(a.size(), 90u * 10u);
  ASSERT_GE(b.size(), a.size() - 1);
  for (std::size_t i = 0; i + 1 < a.size(); ++i) {
    ASSERT_EQ(a[i], b[i]) << "the flights part at frame " << i;
  }
  // AND the campaign's figures are the report's, to the six digits the campaign writes
  const std::string report = ReadFile(out + "/report/report.json");
  const std::string csv = ReadFile(dir.path() + "/campaign/runs.csv");
  const auto same = [&](const std::string& report_key, const std::string& column) {
    const double reported = JsonNumber(report, report_key);
    const double flown = CsvNumber(csv, run, column);
    EXPECT_NEAR(flown, reported, 1e-5 * std::max(1.0, std::abs(reported)))
        << report_key << " against " << column;
  };
  same("touchdown_time_s", "touchdown_time_s");
  same("touchdown_speed_mps", "touchdown_speed_mps");
  same("fitted_exponent_per_s", "fitted_exponent_per_s");
  same("exponent_error_fraction", "exponent_error");
  EXPECT_EQ(CsvNumber(csv, run, "success"), 1.0) << csv;
}

INSTANTIATE_TEST_SUITE_P(Scenarios, LockstepEquivalence,
                         ::testing::Values("static_landing_020", "landing_moving_surface"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

TEST(Campaign, TenSeedsOfTwoScenariosLandInTheShareTheyMust) {
  TempDir dir("campaign_small");
  // GIVEN ten seeds of a static landing and of the landing on the moving surface
  const std::string campaign = dir.WriteFile("small.pbtxt",
                                             "description: \"ten seeds, two scenarios\"\n"
                                             "scenario: \"static_landing_030\"\n"
                                             "scenario: \"landing_moving_surface\"\n"
                                             "seeds: 10\n");
  // WHEN the campaign runs on two workers
  const std::string out = dir.path() + "/out";
  const auto result =
      RunCommand(Binary("flowindi_campaign"),
                 {campaign, "--out", out, "--jobs", "2", "--min-success-rate", "0.9"}, 900);
  // THEN every run is recorded and every scenario lands in at least 9 of its 10 runs
  EXPECT_EQ(result.exit_status, 0) << result.out << result.err;
  EXPECT_EQ(Lines(ReadFile(out + "/runs.csv")).size(), 21u);
  const std::string summary = ReadFile(out + "/summary.json");
  const std::regex rate("\"scenario\": \"([a-z_0-9]+)\".*?\"success_rate\": ([0-9.]+)");
  int groups = 0;
  for (auto it = std::sregex_iterator(summary.begin(), summary.end(), rate);
       it != std::sregex_iterator(); ++it) {
    ++groups;
    EXPECT_GE(std::stod((*it)[2]), 0.9) << (*it)[1] << "\n" << ReadFile(out + "/summary.md");
  }
  EXPECT_EQ(groups, 2) << summary;
  // AND the summary and its plots are written
  EXPECT_NE(ReadFile(out + "/summary.md").find("| static_landing_030 | own | nominal | 10 |"),
            std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(out + "/plots/touchdown_speed.png"));
}

TEST(Campaign, AnInterruptedCampaignResumesWithoutFlyingFinishedRunsAgain) {
  TempDir dir("campaign_resume");
  const std::string campaign =
      dir.WriteFile("resume.pbtxt", "scenario: \"static_landing_030\"\nseeds: 6\nfirst_seed: 40\n");
  const std::string out = dir.path() + "/out";
  const std::string csv = out + "/runs.csv";
  // GIVEN a campaign interrupted (Ctrl-C, to its process group) once two runs are done
  std::vector<std::string> before;
  int interrupted_status = -1;
  {
    runtime::ProcessSpec spec;
    spec.executable = Binary("flowindi_campaign");
    spec.args = {campaign, "--out", out, "--jobs", "1", "--no-plots"};
    runtime::Subprocess process(spec, [](const std::string&, bool) {});
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(300);
    while (Lines(ReadFile(csv)).size() < 3 && std::chrono::steady_clock::now() < deadline &&
           process.Running()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    process.Signal(SIGINT);
    interrupted_status = process.Wait(std::chrono::seconds(30)).value_or(-1);
    before = Lines(ReadFile(csv));
  }
  // THEN it stops with status 1, its finished runs kept, the run in flight not recorded
  EXPECT_EQ(interrupted_status, 1);
  ASSERT_GE(before.size(), 3u);
  ASSERT_LT(before.size(), 7u) << "all runs finished before the interruption";
  // WHEN the same command runs again
  const auto resumed = RunCommand(Binary("flowindi_campaign"),
                                  {campaign, "--out", out, "--jobs", "1", "--no-plots"}, 600);
  // THEN it flies only the rest, and every run is there once, the earlier rows unchanged
  EXPECT_EQ(resumed.exit_status, 0) << resumed.err;
  EXPECT_NE(resumed.err.find(std::to_string(before.size() - 1) + " already in"), std::string::npos)
      << resumed.err;
  const std::vector<std::string> after = Lines(ReadFile(csv));
  ASSERT_EQ(after.size(), 7u);
  for (std::size_t i = 0; i < before.size(); ++i) EXPECT_EQ(after[i], before[i]);
  std::set<std::string> ids;
  for (std::size_t i = 1; i < after.size(); ++i) ids.insert(after[i].substr(0, after[i].find(',')));
  EXPECT_EQ(ids.size(), 6u);
}

// The processes whose command line names `marker` (the campaign file of one test).
std::vector<pid_t> ProcessesNaming(const std::string& marker) {
  std::vector<pid_t> found;
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = ReadFile(entry.path().string() + "/cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find(marker) != std::string::npos) found.push_back(std::stoi(name));
  }
  return found;
}

TEST(Campaign, ARunnerKilledOutrightTakesItsWorkersWithIt) {
  TempDir dir("campaign_killed");
  const std::string campaign = dir.WriteFile(
      "killed.pbtxt", "scenario: \"undulating_translation\"\nseeds: 8\nfirst_seed: 60\n");
  runtime::ProcessSpec spec;
  spec.executable = Binary("flowindi_campaign");
  spec.args = {campaign, "--out", dir.path() + "/out", "--jobs", "2", "--no-plots"};
  runtime::Subprocess process(spec, [](const std::string&, bool) {});
  // GIVEN a campaign flying on two workers
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (ProcessesNaming(campaign).size() < 3 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(ProcessesNaming(campaign).size(), 3u) << "the runner and its two workers";
  // WHEN the runner alone is killed with SIGKILL (no chance to stop them itself; not its
  // process group, which Subprocess::Signal would reach)
  ::kill(process.pid(), SIGKILL);
  process.Wait(std::chrono::seconds(10));
  // THEN its workers are gone too at once, not flying their runs (several seconds each over
  // terrain) to the end for nobody
  const auto gone_by = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
  while (!ProcessesNaming(campaign).empty() && std::chrono::steady_clock::now() < gone_by) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(ProcessesNaming(campaign).empty());
}

TEST(Campaign, ABadCampaignFileIsRefusedWithItsPosition) {
  TempDir dir("campaign_bad");
  // GIVEN a file with an unknown perturbation parameter on line 6, and one with a typo'd field
  const std::string bad_parameter = dir.WriteFile(
      "bad_parameter.pbtxt",
      "scenario: \"static_landing_020\"\nseeds: 2\nperturbations {\n  name: \"mismatch\"\n"
      "  perturbation {\n    parameter: \"vehicle.weight\"\n    apply: SCALE\n"
      "    distribution { uniform { low: 0.8 high: 1.2 } }\n  }\n}\n");
  const std::string bad_field =
      dir.WriteFile("bad_field.pbtxt", "scenario: \"static_landing_020\"\nsedes: 2\n");
  const std::string no_scenario = dir.WriteFile("missing.pbtxt", "scenario: \"nowhere\"\n");
  // WHEN flowindi_campaign reads them, THEN each is refused, exit 2, naming file:line:col
  const auto parameter = RunCommand(Binary("flowindi_campaign"), {bad_parameter}, 60);
  EXPECT_EQ(parameter.exit_status, 2);
  EXPECT_NE(parameter.err.find("unknown parameter 'vehicle.weight'"), std::string::npos)
      << parameter.err;
  EXPECT_NE(parameter.err.find(bad_parameter + ":6:5"), std::string::npos) << parameter.err;
  const auto field = RunCommand(Binary("flowindi_campaign"), {bad_field}, 60);
  EXPECT_EQ(field.exit_status, 2);
  EXPECT_NE(field.err.find(bad_field + ":2:1"), std::string::npos) << field.err;
  const auto missing = RunCommand(Binary("flowindi_campaign"), {no_scenario}, 60);
  EXPECT_EQ(missing.exit_status, 2);
  EXPECT_NE(missing.err.find("no scenario 'nowhere'"), std::string::npos) << missing.err;
  EXPECT_NE(missing.err.find(no_scenario + ":1:"), std::string::npos) << missing.err;
}

}  // namespace
}  // namespace flowindi::testing
