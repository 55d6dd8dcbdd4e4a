"""Constants and choices shared by the library and the command line.

No jax here (nor anything heavy): the command-line parser reads its choices from this module
and stays light, with no copies to keep in step.
"""

from __future__ import annotations

import math

GRAVITY = 9.80665
"""Standard acceleration of gravity g_n, m/s^2 (ISO 80000-3): static loads and the g unit of
logged accelerations."""

WK_KINDS = ("iso2631", "eq17", "eq16")
"""Wk weightings: the ISO 2631-1 band-limited Wk, and the report's eqs. (17) and (16)."""

DAMPER_KINDS = ("table", "linear", "ehsa")
"""Damper presets of the Sunswift VII: dynamometer tables, linear fits, the generator damper."""

PRESETS = ("sunswift-vii",)
"""Vehicle presets shipped in ``ehsa_jax/data``."""

SEATS: dict[str, tuple[float, float]] = {
    # Sunswift VII seats (x forward, y left of the CoG, m). ASSUMED, not from the report (which gives no
    # seat positions, only four seated 70 kg occupants and the CoG 1.772 m behind the front axle,
    # 1.348 m ahead of the rear, 0.81 m from each side): front row 1.42 m behind the front axle,
    # rear row 0.90 m behind it, seat centres 0.38 m either side of the centre line, right-hand drive.
    "driver": (0.35, -0.38),
    "passenger": (0.35, 0.38),
    "rear_left": (-0.55, 0.38),
    "rear_right": (-0.55, -0.38),
}
"""Seat presets of the Sunswift VII by name (``seats="driver"``, ``--seats driver passenger``; docs/comfort.md)."""

MODELS = ("full", "quarter")
AXLES = ("front", "rear")
FULL_CORNERS = ("FL", "FR", "RL", "RR")

ISO_CLASSES: dict[str, tuple[float, float, float]] = {
    # class: (lower bound, geometric mean, upper bound) of Gd(n0), m^3 (ISO 8608 Table)
    "A": (0.0, 16e-6, 32e-6),
    "B": (32e-6, 64e-6, 128e-6),
    "C": (128e-6, 256e-6, 512e-6),
    "D": (512e-6, 1024e-6, 2048e-6),
    "E": (2048e-6, 4096e-6, 8192e-6),
    "F": (8192e-6, 16384e-6, 32768e-6),
    "G": (32768e-6, 65536e-6, 131072e-6),
    "H": (131072e-6, 262144e-6, math.inf),
}
"""ISO 8608 road classes: (lower bound, geometric mean, upper bound) of Gd(n0), m^3."""
ISO_LETTERS = tuple(ISO_CLASSES)

N0 = 0.1
"""ISO 8608 reference spatial frequency n0, cycles/m."""

DEFAULT_CUTOFF = 0.01
"""Default lower cut-off spatial frequency of the road shape filter, cycles/m (wavelength 100 m)."""

COMFORT_LIMIT_M_S2 = 1.6
"""The report's comfort limit on a_wz, m/s^2."""

XI_RMS_MAX = 1.0 / 3.0
"""Road-holding limit on RMS xi used by the design optimiser (3-sigma lift-off margin)."""

ACCEL_FILTER_S = 2e-3
"""Time constant tau_a (s) of a controlled load's wheel-accelerometer filter by default
(``dampers.DEFAULT_ACCEL_FILTER``; why this value: its docstring, ``docs/control.md``)."""

CONSTRAINTS = ("none", "xi", "stroke", "awz")
"""First constraint broken in a run: none, wheel lift-off (xi >= 1), stroke limits, a_wz(CoG)."""

REPORT_SPEEDS_KMH = (10.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0)
"""The speeds of the report's Table 10, km/h."""

GRADIENT_MODES = ("auto", "reverse", "forward")
"""How sensitivities are differentiated: chosen from the measured costs, reverse or forward mode."""

DESIGN_VARIABLES = ("external_resistance", "transmission_ratio", "battery_voltage", "supercap_voltage")
"""Generator-damper leaves the EHSA design optimiser may move (battery_voltage: a BatteryBridge load's voltage;
supercap_voltage: a SupercapBridge load's initial voltage, its operating point)."""

REPORT_SWEEP_FIGURES = ("fig23", "fig24", "fig25", "fig26", "fig27")
"""The report's one-at-a-time sensitivity figures (section 7.2)."""

MAX_SEED = 2**32
"""Road seed ids are below 2^32 (two 32-bit Threefry key words)."""

SUMMARY_POINTS = ("front", "rear", "CoG")
"""Where seed-averaged metrics are summarised: an axle (the mean of its two corners) or the CoG."""

DEFAULT_GRADIENT_METRICS = ("power_mean_W", "xi_rms", "awz_m_s2")
"""The metrics a sensitivity differentiates unless told otherwise."""

ONE_THIRD_OCTAVE_HZ = (
    0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8,
    1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0,
    10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0, 63.0, 80.0,
    100.0, 125.0, 160.0, 200.0, 250.0, 315.0, 400.0,
)
"""Nominal one-third-octave band centre frequencies (Hz) of ISO 2631-1, 0.1 to 400 Hz."""

REPRODUCE_STAGES: dict[str, str] = {
    "static": "Fig. 12: static check, corner loads and deflections",
    "road": "Figs. 14 and 19: ISO 8608 road profile and its spatial PSD",
    "wk": "Fig. 18: Wk weighting filters against ISO 2631-1",
    "cutoff": "Table 10 and Figs. 20-22: cut-off roughness, power against roughness and speed",
    "calibration": "Section 8.3: roughness calibrated to the logged damper velocity",
    "sensitivity": "Figs. 23-27: parameter sensitivity by one-at-a-time sweeps and by AD gradients",
    "design": "EHSA design: the generator load for the most electrical power within the ride limits",
    "suspension": "Beyond the report's model: tyre damping, progressive tyre, friction and stops, each alone",
}
"""The stages of ``ehsa-jax reproduce`` in the report's order: name -> title (``report.STAGES``
runs them; the command's help lists them without importing the library)."""

ROAD_MAX_SEEDS = 16
"""Most road profiles the ``reproduce`` road stage draws (its figure shows each)."""

MAX_PROCESSES = 4096
"""Most processes sharing one study folder (the command line's --process-count; its other counts
are bounded by MAX_SEEDS, MAX_SCAN_POINTS, MAX_ITERATIONS, MAX_BATCH_SIZE below)."""

# --------------------------------------------------------------------------------------
# Upper bounds of the inputs (issue 16): every count and size a request can ask for is bounded,
# so a mistyped value gets a clear error instead of an overflow, a hang or the OOM killer.
# The memory a request needs is estimated too (``_limits``, limit ``MEMORY_LIMIT_ENV``).

MAX_RUN_STEPS = 2**30
"""Most time steps of one run (warm-up + measured, and the rear-wheel road history): step
counters are 32-bit integers inside the compiled program (1.07e9 steps: 12.4 days at 1 ms)."""

DT_MIN = 1e-6
"""Smallest time step, s."""

SPEED_MAX_M_S = 1000.0
"""Largest vehicle speed, m/s (3600 km/h; no road vehicle comes near)."""

WHEELBASE_MAX_M = 100.0
"""Largest wheelbase of a road profile's rear-wheel delay, m."""

MAX_SEEDS = 2**24
"""Most road seeds one call may ask for (16.8 million; the memory estimate usually stops far
fewer)."""

MAX_BATCH_SIZE = 2**16
"""Most columns per compiled batch."""

MAX_WORKERS = 1024
"""Most threads running batches."""

MAX_SCAN_POINTS = 10_000
"""Most points of a scan or sweep (``optimise_ehsa``'s ``n_scan``, ``one_at_a_time``'s factors)."""

MAX_ITERATIONS = 10_000
"""Most iterations of an iterative solver (``calibrate``'s ``max_iter``, BFGS ``max_steps``,
barrier stages)."""

MAX_FREQ_POINTS = 2**22
"""Most frequency points of the spectral engine's grid (``n_freq``)."""

MAX_BINS = 100_000
"""Most histogram bins (``analyse``)."""

MEMORY_LIMIT_ENV = "EHSA_JAX_MEMORY_LIMIT"
"""Environment variable: the memory (bytes; suffixes k, M, G, T and KiB, MiB, GiB, TiB
accepted) a request may need before it is refused. Default ``MEMORY_FRACTION`` of the
physical memory (or of the cgroup limit, when lower)."""

MEMORY_FRACTION = 0.75
"""Default memory limit of a request: this fraction of the physical memory."""

CALIBRATION_TARGETS = (
    "power_mean_W", "power_rms_W", "power_electrical_W", "tyre_power_W", "damper_velocity_rms_m_s",
    "stroke_rms_m", "stroke_max_m", "xi_rms", "xi_max", "awz_m_s2",
)
"""Metrics ``calibrate`` can match: positive and growing with the roughness Gd (``stroke_min_m``
is negative; ``power_electrical_W`` needs generator dampers; the harvester's loss breakdown is not a
measured quantity)."""
