// flowindi_campaign: Monte Carlo campaigns of simulated flights in one process per worker,
// without DDS (DESIGN.md §9). See --help.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include "flowindi/campaign/campaign.h"
#include "flowindi/campaign/flight_metrics.h"
#include "flowindi/campaign/perturbation.h"
#include "flowindi/campaign/runner.h"
#include "flowindi/runtime/cli.h"

namespace {

namespace fc = flowindi::campaign;
namespace rt = flowindi::runtime;

int ListParameters() {
  std::printf("%-44s %-10s %s\n", "parameter", "unit", "what it changes in the simulated world");
  for (const fc::ParameterInfo& p : fc::Parameters()) {
    std::printf("%-44s %-10s %s\n", p.name, p.unit, p.what);
  }
  std::printf("\nphoto:<name> textures are read from %s (FLOWINDI_TEXTURE_DIR overrides).\n",
              fc::PhotoTextureDir().c_str());
  return rt::kExitOk;
}

// One run in this process, with its truth log if asked: for looking into a run of a campaign.
// Every frame of a run as CSV: the controller's view and the truth side by side.
void WriteFrames(const fc::FlightRecord& record, const std::string& path) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (file == nullptr) throw std::invalid_argument("--frames: cannot create '" + path + "'");
  std::fprintf(file,
               "t_s,stepped,mode,faults,flow_x,flow_y,flow_z,setpoint_x,setpoint_y,setpoint_z,"
               "pitch_rad,roll_rad,thrust_N,gdagger_xx,gdagger_yy,gdagger_zz,height_estimate_m,"
               "height_m,vz_rel_mps,true_flow_x,true_flow_y,true_flow_z,true_gdagger_zz,contact,"
               "flow_valid,inliers,spread_px,raw_flow_x,raw_flow_y,raw_flow_z\n");
  for (const fc::FrameSample& f : record.frames) {
    const double g_zz = f.G[8];
    std::fprintf(file,
                 "%.6f,%d,%u,%u,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,"
                 "%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%d,%d,%u,%.4g,%.6g,%.6g,%.6g\n",
                 static_cast<double>(f.stamp_ns) * 1e-9, f.stepped ? 1 : 0, f.mode, f.faults,
                 f.flow_radps.x(), f.flow_radps.y(), f.flow_radps.z(), f.setpoint_radps.x(),
                 f.setpoint_radps.y(), f.setpoint_radps.z(), f.command.x(), f.command.y(),
                 f.command.z(), f.effectiveness_inverse[0], f.effectiveness_inverse[4],
                 f.effectiveness_inverse[8], f.height_estimate_m, f.height_m,
                 f.velocity_mps.z() - f.platform_velocity_mps.z(), f.true_flow_radps.x(),
                 f.true_flow_radps.y(), f.true_flow_radps.z(), g_zz != 0.0 ? 1.0 / g_zz : 0.0,
                 f.contact ? 1 : 0, f.flow_valid ? 1 : 0, f.inliers, f.spread_px,
                 f.raw_flow_radps.x(), f.raw_flow_radps.y(), f.raw_flow_radps.z());
  }
  std::fclose(file);
}

int FlyOne(const fc::Campaign& campaign, const std::string& id, const std::string& truth_log,
           const std::string& frames) {
  for (const fc::PlannedRun& run : campaign.runs()) {
    if (run.id != id) continue;
    fc::FlightSetup setup = campaign.Setup(run);
    setup.truth_log = truth_log;
    const fc::FlightRecord record = fc::FlyLockstep(setup);
    if (!frames.empty()) WriteFrames(record, frames);
    const fc::FlightMetrics metrics = fc::Evaluate(record, campaign.criteria().hold_settle_s);
    const fc::Verdict verdict = fc::Judge(record, metrics, campaign.criteria());
    std::printf("run %s: %s (%.2f s simulated in %.2f s, %llu frames, %llu lost)\n", id.c_str(),
                verdict.reason.c_str(), record.duration_s, record.wall_s,
                static_cast<unsigned long long>(record.frames.size()),
                static_cast<unsigned long long>(record.frames_lost));
    for (const fc::LandingMetrics& l : metrics.landings) {
      std::printf(
          "  landing at theta_z* = %.3f from t = %.2f s: touchdown %s s at %s m/s [%s]; exponent "
          "%s vs %.4f (error %s); true height at shutdown %s m\n",
          l.setpoint_z_radps, l.start_s,
          l.touchdown_time_s ? std::to_string(*l.touchdown_time_s).c_str() : "n/a",
          l.touchdown_speed_mps ? std::to_string(*l.touchdown_speed_mps).c_str() : "n/a",
          l.touchdown_speed_source.c_str(),
          l.fitted_exponent_per_s ? std::to_string(*l.fitted_exponent_per_s).c_str() : "n/a",
          l.expected_exponent_per_s,
          l.exponent_error ? std::to_string(*l.exponent_error).c_str() : "n/a",
          l.shutdown_height_m ? std::to_string(*l.shutdown_height_m).c_str() : "n/a");
    }
    for (const fc::HoldMetrics& h : metrics.holds) {
      std::printf("  hold from %.2f to %.2f s: true flow RMS %.4f %.4f %.4f rad/s (%llu samples)\n",
                  h.start_s, h.end_s, h.true_tracking_rms_radps.x(), h.true_tracking_rms_radps.y(),
                  h.true_tracking_rms_radps.z(), static_cast<unsigned long long>(h.samples));
    }
    if (record.mission_failed) std::printf("mission:\n%s", record.mission_transcript.c_str());
    return verdict.success ? rt::kExitOk : rt::kExitFailure;
  }
  std::cerr << "flowindi_campaign: no run '" << id << "' in " << campaign.path()
            << " (--list-runs lists them)\n";
  return rt::kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  rt::CliApp app(
      "flowindi_campaign",
      "Monte Carlo campaigns of simulated flights (DESIGN.md §9: one process, no DDS). A "
      "campaign file (CampaignConfig, deploy/campaigns/*.pbtxt) lists scenarios, controllers, "
      "seeds and perturbation sets; each run flies the scenario with its seed changed, the "
      "drawn perturbations applied to the simulated world (never to what the controller "
      "assumes), through the same cores the distributed pipeline runs (simulator, vision, "
      "estimator, controller, the console's mission) in lockstep, and is judged against "
      "share/flowindi/config/success.pbtxt. Runs are spread over --jobs worker processes; each "
      "finished run is appended to OUT/runs.csv at once, so Ctrl-C keeps every finished run and "
      "the same command resumes. At the end: OUT/runs.json, summary.md (success rate with its 95 "
      "% Wilson interval, touchdown speed and exponent error percentiles, tracking, "
      "identification, CPU per control step, per scenario, controller and set), summary.json "
      "and the plots (OUT/plots/). Exit status 1 if interrupted or a group's success rate is "
      "below --min-success-rate; 2 for a bad campaign file (file:line:col).");
  std::string campaign_path;
  std::string out_dir;
  int jobs = 2;
  bool restart = false;
  bool no_plots = false;
  bool list_parameters = false;
  bool list_runs = false;
  std::string filter;
  std::string run_id;
  std::string truth_log;
  std::string frames;
  double min_success_rate = -1.0;
  CLI::App& cli = app.cli();
  cli.add_option("campaign", campaign_path, "Campaign file (.pbtxt)");
  cli.add_option("-o,--out", out_dir,
                 "Output folder (default ./flowindi_campaigns/<campaign name>); an existing "
                 "one of the same campaign is resumed");
  cli.add_option("-j,--jobs", jobs, "Worker processes (default 2)")->check(CLI::Range(1, 256));
  cli.add_flag("--restart", restart, "Forget the runs already in the output folder");
  cli.add_option("--filter", filter,
                 "Fly only the runs whose id matches this regex "
                 "(<scenario>/<controller>/<set>/<seed>)");
  cli.add_flag("--no-plots", no_plots, "Do not draw the plots");
  cli.add_option("--min-success-rate", min_success_rate,
                 "Exit 1 if any scenario/controller/set succeeds in fewer of its runs than this")
      ->check(CLI::Range(0.0, 1.0));
  cli.add_flag("--list-parameters", list_parameters,
               "List the parameters a perturbation can "
               "draw, and exit");
  cli.add_flag("--list-runs", list_runs, "List the campaign's run ids, and exit");
  cli.add_option("--run", run_id, "Fly this one run here and print its figures");
  cli.add_option("--truth-log", truth_log, "With --run: write its truth log (CSV) to this file");
  cli.add_option("--frames", frames,
                 "With --run: write every frame (telemetry beside the truth, CSV) to this file");
  return app.Run(argc, argv, [&] {
    if (list_parameters) return ListParameters();
    if (campaign_path.empty()) {
      std::cerr << "flowindi_campaign: a campaign file is needed (see --help)\n";
      return rt::kExitUsage;
    }
    const fc::Campaign campaign = fc::Campaign::Load(campaign_path);
    if (list_runs) {
      for (const fc::PlannedRun& run : campaign.runs()) std::printf("%s\n", run.id.c_str());
      return rt::kExitOk;
    }
    if (!run_id.empty()) return FlyOne(campaign, run_id, truth_log, frames);
    fc::RunnerOptions options;
    options.out_dir = out_dir.empty() ? "flowindi_campaigns/" +
                                            std::filesystem::path(campaign_path).stem().string()
                                      : out_dir;
    options.jobs = jobs;
    options.restart = restart;
    options.filter = filter;
    options.plots = !no_plots;
    options.min_success_rate = min_success_rate;
    return fc::RunCampaign(campaign, options);
  });
}
