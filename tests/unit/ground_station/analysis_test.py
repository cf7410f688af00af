#!/usr/bin/python3
"""The flight report and plots on flights whose answers are known in closed form.

GIVEN a flight that hovers at 3 m, then lands at theta_z* = -0.1 rad/s with its height exactly
3 exp(-0.1 (t - t_land)), a known sinusoidal tracking error, and an identified G-dagger 5 %
above the truth of eq. linearG, the report must give back those numbers, from the exporter's
per-topic CSV files and from the batch runner's single CSV alike.
"""

import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

SOURCE_DIR = os.environ.get("FLOWINDI_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", "..", ".."))
BIN_DIR = os.environ.get("FLOWINDI_BIN_DIR", "")
sys.path.insert(0, os.path.join(SOURCE_DIR, "ground_station", "analysis"))

import flowindi_analysis  # noqa: E402
from flowindi_analysis import flight_data, plots, report, success  # noqa: E402

MASS_KG = 1.2
GRAVITY = 9.81
T_LAND_S = 2.0
THETA_Z = -0.1
ERROR_AMPLITUDE = (0.02, 0.01, 0.005)  # [rad/s] sinusoidal tracking error of x, y, z
G_INV_BIAS = 1.05                     # identified / true G-dagger


def synthetic(rate_hz=100.0, touchdown_height_m=0.05, land=True):
    """Samples of the flight described in the module docstring."""
    dt = 1.0 / rate_hz
    t = np.arange(0.0, 60.0, dt)
    tau = np.clip(t - T_LAND_S, 0.0, None)
    h = 3.0 * np.exp(THETA_Z * tau) if land else np.full_like(t, 3.0)
    vz = np.where(t > T_LAND_S, THETA_Z * h, 0.0) if land else np.zeros_like(t)
    mode = np.where(t < T_LAND_S, 1, 3) if land else np.full(len(t), 1)
    td = np.nonzero(h < touchdown_height_m)[0]
    end = td[0] + 1 if land and len(td) else len(t)
    if land and len(td):
        mode[td[0]:] = 4
    t, h, vz, mode = t[:end + 30], h[:end + 30], vz[:end + 30], mode[:end + 30]
    if land and len(td):
        mode[td[0]:] = 4
        h[td[0]:] = np.maximum(h[td[0]:], 0.0)
    setpoint = np.zeros((len(t), 3))
    setpoint[mode >= 3, 2] = THETA_Z
    phase = 2 * math.pi * 1.3 * t
    error = np.column_stack([a * np.sin(phase) for a in ERROR_AMPLITUDE])
    flow = setpoint + error
    thrust = MASS_KG * GRAVITY
    G = np.zeros((len(t), 9))
    G[:, 0] = thrust / (MASS_KG * h)    # eq. linearG at theta = phi = 0, c = 1
    G[:, 4] = -thrust / (MASS_KG * h)
    G[:, 8] = 1.0 / (MASS_KG * h)
    G_inv = np.zeros((len(t), 9))
    G_inv[:, [0, 4, 8]] = G_INV_BIAS / G[:, [0, 4, 8]]
    return dict(t=t, h=h, vz=vz, mode=mode, setpoint=setpoint, flow=flow, G=G, G_inv=G_inv,
                touchdown_index=td[0] if land and len(td) else None, thrust=thrust)


def write_export_dir(path, s, impact_speed=0.004):
    """The CSV files flowindi_log_export writes (the columns the analysis reads)."""
    os.makedirs(path, exist_ok=True)
    stamps = np.round(s["t"] * 1e9).astype(np.int64) + 5_000_000_000
    meta = ["receive_time_ns", "source_timestamp_ns", "writer_guid", "writer_sequence"]
    with open(os.path.join(path, "control_telemetry.csv"), "w", newline="") as f:
        w = csv.writer(f)
        cols = (["stamp_ns", "mode", "estimator", "dims", "fault_flags"] +
                ["flow_radps_%d" % i for i in range(3)] + ["setpoint_radps_%d" % i for i in range(3)] +
                ["command_%d" % i for i in range(3)] + ["effectiveness_%d" % i for i in range(9)] +
                ["effectiveness_inverse_%d" % i for i in range(9)])
        w.writerow(meta + cols)
        for k in range(len(s["t"])):
            w.writerow([0, 0, "00", k + 1, stamps[k], s["mode"][k], 1, 3, 0] + list(s["flow"][k]) +
                       list(s["setpoint"][k]) + [0.0, 0.0, s["thrust"]] + [0.0] * 9 + list(s["G_inv"][k]))
    with open(os.path.join(path, "sim_truth.csv"), "w", newline="") as f:
        w = csv.writer(f)
        cols = (["stamp_ns", "height_above_surface_m", "touchdown", "contact", "impact_speed_mps"] +
                ["%s_%d" % (n, i) for n in ("position_m", "platform_position_m", "velocity_mps",
                                            "platform_velocity_mps", "flow_radps") for i in range(3)] +
                ["G_%d" % i for i in range(9)])
        w.writerow(meta + cols)
        td = s["touchdown_index"]
        for k in range(len(s["t"])):
            touched = td is not None and k >= td
            w.writerow([0, 0, "00", k + 1, stamps[k], s["h"][k], int(touched), int(touched),
                        impact_speed if touched else 0.0, 0.0, 0.0, s["h"][k], 0.0, 0.0, 0.0,
                        0.0, 0.0, s["vz"][k], 0.0, 0.0, 0.0] + list(s["setpoint"][k]) + list(s["G"][k]))


def write_batch_csv(path, s):
    """The layout of flowindi_controller_sim --csv."""
    names = ["idle", "hover", "track", "land", "touchdown", "disarmed", "failsafe"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "d_x_m", "d_y_m", "d_z_m", "dr_x_m", "dr_y_m", "dr_z_m", "relative_height_m",
                    "v_x_mps", "v_y_mps", "v_z_mps", "rel_v_x_mps", "rel_v_y_mps", "rel_v_z_mps",
                    "theta_x_radps", "theta_y_radps", "theta_z_radps",
                    "theta_dot_x_radps2", "theta_dot_y_radps2", "theta_dot_z_radps2",
                    "setpoint_x_radps", "setpoint_y_radps", "setpoint_z_radps", "pitch_rad", "roll_rad", "thrust_N",
                    "identified_diag_0", "identified_diag_1", "identified_diag_2",
                    "applied_inverse_diag_0", "applied_inverse_diag_1", "applied_inverse_diag_2",
                    "true_G_diag_0", "true_G_diag_1", "true_G_diag_2",
                    "true_G_inverse_diag_0", "true_G_inverse_diag_1", "true_G_inverse_diag_2",
                    "p_trace", "height_estimate_m", "mode", "faults", "saturation", "flow_valid"])
        for k in range(len(s["t"])):
            gi = s["G_inv"][k][[0, 4, 8]]
            g = s["G"][k][[0, 4, 8]]
            w.writerow([s["t"][k], 0, 0, s["h"][k], 0, 0, 0, s["h"][k], 0, 0, s["vz"][k], 0, 0, s["vz"][k]] +
                       list(s["flow"][k]) + [0, 0, 0] + list(s["setpoint"][k]) + [0, 0, s["thrust"]] +
                       list(gi) + list(gi) + list(g) + list(1.0 / g) +
                       [1.0, s["h"][k], names[s["mode"][k]], 0, 0, 1])


class ReportOnKnownFlight(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="gs_analysis_")
        self.s = synthetic()

    def tearDown(self):
        self.tmp.cleanup()

    def check_landing(self, landing, expect_impact_speed=None):
        # Touchdown where the height crosses 5 cm: t = t_land + ln(0.05/3) / theta_z
        expected_td = T_LAND_S + math.log(0.05 / 3.0) / THETA_Z
        self.assertAlmostEqual(landing["touchdown_time_s"], expected_td, delta=0.011)
        self.assertAlmostEqual(landing["theta_z_setpoint_radps"], THETA_Z, places=12)
        # The height is exactly exponential: the fit gives theta_z*/c_z
        self.assertAlmostEqual(landing["fitted_exponent_per_s"], THETA_Z, delta=1e-6)
        self.assertLess(landing["exponent_error_fraction"], 1e-5)
        # RMS of a sinusoid of amplitude A over whole-ish periods is A / sqrt(2)
        for axis in range(3):
            self.assertAlmostEqual(landing["tracking_rms_radps"][axis],
                                   ERROR_AMPLITUDE[axis] / math.sqrt(2), delta=0.02 * ERROR_AMPLITUDE[axis])
        # The identified G-dagger sits 5 % above the truth on every axis
        diagonal = landing["identified_vs_truth"]["diagonal"]
        self.assertEqual(landing["identified_vs_truth"]["matrix"], "G-dagger")
        for axis in "xyz":
            self.assertAlmostEqual(diagonal[axis]["median_relative_error"], G_INV_BIAS - 1.0, delta=1e-6)
        if expect_impact_speed is not None:
            self.assertAlmostEqual(landing["touchdown_speed_mps"], expect_impact_speed, places=9)

    def test_report_from_the_exporter_csv(self):
        path = os.path.join(self.tmp.name, "flight_csv")
        write_export_dir(path, self.s, impact_speed=0.0042)
        result = report.flight_report(flight_data.load(path))
        self.assertEqual(len(result["landings"]), 1)
        self.check_landing(result["landings"][0], expect_impact_speed=0.0042)
        self.assertEqual(result["landings"][0]["touchdown_speed_source"], "truth impact speed")

    def test_report_from_the_batch_runner_csv(self):
        path = os.path.join(self.tmp.name, "paper.csv")
        write_batch_csv(path, self.s)
        flight = flight_data.load(path)
        self.assertEqual(int(flight.telemetry["estimator"][0]), 1)  # identified == applied: G-dagger
        result = report.flight_report(flight)
        self.assertEqual(len(result["landings"]), 1)
        self.check_landing(result["landings"][0])
        # No impact speed in that layout: the vertical speed at shutdown, |theta_z h| = 0.005 m/s
        self.assertAlmostEqual(result["landings"][0]["touchdown_speed_mps"], 0.005, delta=2e-4)

    def test_hover_only_flight_has_no_landing(self):
        path = os.path.join(self.tmp.name, "hover_csv")
        write_export_dir(path, synthetic(land=False))
        result = report.flight_report(flight_data.load(path))
        self.assertEqual(result["landings"], [])
        self.assertIn("no landing", report.format_report(result))

    def test_figures_are_written(self):
        path = os.path.join(self.tmp.name, "flight_csv")
        write_export_dir(path, self.s)
        flight = flight_data.load(path)
        landing_png = plots.landing_figure([flight, flight], os.path.join(self.tmp.name, "landing.png"))
        three_png = plots.three_column_figure(flight, os.path.join(self.tmp.name, "three.png"))
        for png in (landing_png, three_png):
            with open(png, "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
            self.assertGreater(os.path.getsize(png), 20000)


@unittest.skipUnless(BIN_DIR, "FLOWINDI_BIN_DIR not set (run through ctest)")
class ReportCommand(unittest.TestCase):
    def run_tool(self, *args):
        return subprocess.run([os.path.join(BIN_DIR, args[0])] + list(args[1:]),
                              capture_output=True, text=True, timeout=120)

    def test_help_explains_usage_and_exit_status(self):
        for tool in ("flowindi_report", "flowindi_plot"):
            done = self.run_tool(tool, "--help")
            self.assertEqual(done.returncode, 0)
            self.assertIn("Usage:", done.stdout)
            self.assertIn("Exit status", done.stdout)

    def test_require_touchdown_passes_a_landing_and_fails_a_hover(self):
        with tempfile.TemporaryDirectory(prefix="gs_report_") as tmp:
            landed = os.path.join(tmp, "landed_csv")
            write_export_dir(landed, synthetic())
            done = self.run_tool("flowindi_report", landed, "--out", os.path.join(tmp, "r1"),
                                 "--require-touchdown")
            self.assertEqual(done.returncode, 0, done.stderr)
            self.assertIn("height exponent -0.1000 1/s vs theta_z*/c_z = -0.1000 1/s", done.stdout)
            with open(os.path.join(tmp, "r1", "report.json")) as f:
                self.assertEqual(len(json.load(f)["landings"]), 1)
            for png in ("landing.png", "three_column.png"):
                self.assertTrue(os.path.exists(os.path.join(tmp, "r1", png)))
            hovered = os.path.join(tmp, "hover_csv")
            write_export_dir(hovered, synthetic(land=False))
            done = self.run_tool("flowindi_report", hovered, "--out", os.path.join(tmp, "r2"),
                                 "--require-touchdown", "--no-plots")
            self.assertEqual(done.returncode, 1)
            self.assertIn("FAILED: no landing", done.stderr)

    def test_the_verdict_takes_its_limits_from_the_success_file(self):
        # GIVEN a landing that touches down at 0.004 m/s and a success file allowing 0.001 m/s
        with tempfile.TemporaryDirectory(prefix="gs_report_") as tmp:
            landed = os.path.join(tmp, "landed_csv")
            write_export_dir(landed, synthetic())
            strict = os.path.join(tmp, "strict.pbtxt")
            with open(strict, "w") as f:
                f.write("# stricter\nmax_touchdown_speed_mps: 0.001\nmax_exponent_error: 0.15\n"
                        "max_hold_rms_radps: 0.1\nhold_settle_s: 2\n")
            # WHEN the report checks it with that file, THEN it fails on the touchdown speed
            done = self.run_tool("flowindi_report", landed, "--out", os.path.join(tmp, "r"),
                                 "--check-flight", "--no-plots", "--success", strict)
            self.assertEqual(done.returncode, 1)
            self.assertIn("touchdown speed", done.stderr)
            # AND a flag still overrides the file
            done = self.run_tool("flowindi_report", landed, "--out", os.path.join(tmp, "r"),
                                 "--check-flight", "--no-plots", "--success", strict,
                                 "--max-touchdown-speed", "5")
            self.assertEqual(done.returncode, 0, done.stderr)


class ModesMatchTheWireContract(unittest.TestCase):
    """The Python side keeps its own copy of the controller's modes; the C++ components share
    flowindi_msgs/controller_mode.h. Both must say what Telemetry.idl says."""

    def idl_modes(self):
        import re
        with open(os.path.join(SOURCE_DIR, "idl", "flowindi_msgs", "msg", "Telemetry.idl")) as f:
            found = re.findall(r"const uint8 CONTROLLER_MODE_(\w+) = (\d+);", f.read())
        return {int(value): name.lower() for name, value in found}

    def test_python_names_and_values_are_the_idl_constants(self):
        modes = self.idl_modes()
        self.assertEqual(len(modes), 7)
        self.assertEqual(flowindi_analysis.MODE_NAMES, [modes[i] for i in range(len(modes))])
        for value, name in modes.items():
            constant = getattr(flowindi_analysis, "MODE_" + name.upper(), None)
            if constant is not None:
                self.assertEqual(constant, value, name)

    def test_the_cpp_table_of_names_is_the_idl_constants(self):
        import re
        path = os.path.join(SOURCE_DIR, "idl", "include", "flowindi_msgs", "controller_mode.h")
        with open(path) as f:
            text = f.read()
        table = re.search(r"kControllerModeNames = \{([^}]*)\}", text).group(1)
        names = re.findall(r'"(\w+)"', table)
        values = {name.lower(): int(v) for name, v in re.findall(r"k(\w+) = (\d+),", text)}
        modes = self.idl_modes()
        self.assertEqual(names, [modes[i] for i in range(len(modes))])
        self.assertEqual(values, {name: value for value, name in modes.items()})


class SuccessCriteria(unittest.TestCase):
    def test_the_shipped_file_sets_every_field(self):
        values = success.read_success(os.path.join(SOURCE_DIR, "deploy", "config", "success.pbtxt"))
        self.assertEqual(set(values), set(success.FIELDS))
        self.assertEqual(values["max_touchdown_speed_mps"], 0.5)

    def test_a_bad_line_or_a_missing_field_is_named(self):
        with tempfile.TemporaryDirectory(prefix="gs_success_") as tmp:
            bad = os.path.join(tmp, "bad.pbtxt")
            with open(bad, "w") as f:
                f.write("max_touchdown_speed_mps: 0.5\nmax_speed: 3\n")
            with self.assertRaisesRegex(ValueError, "bad.pbtxt:2: expected one of"):
                success.read_success(bad)
            with open(bad, "w") as f:
                f.write("max_touchdown_speed_mps: 0.5\n")
            with self.assertRaisesRegex(ValueError, "sets no max_exponent_error"):
                success.read_success(bad)


if __name__ == "__main__":
    unittest.main(verbosity=2)
