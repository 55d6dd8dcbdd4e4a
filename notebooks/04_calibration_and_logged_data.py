# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 Calibration and logged-data analysis (the report's section 8)
#
# **Purpose.** Analyse a logged run the way the report did (potentiometer stroke -> damper
# velocity -> force and power from the Table 6 map, histograms, ISO 2631 a_wz), then find the road
# roughness at which the simulator reproduces the measured RMS damper velocity at the measured
# speed (section 8.3) and compare the simulated power there. The log used here is the synthetic
# example shipped with the package (made by the simulator at 55.44 km/h with sensor noise); use
# your own CSV in the documented format (`docs/logged_data.md`).

# %%
import os
from importlib import resources

import numpy as np
from IPython.display import Image

import ehsa_jax as ej
from ehsa_jax.analysis import analyse, read_log
from ehsa_jax.plots import plot_log

QUICK = bool(os.environ.get("EHSA_QUICK"))  # the test suite runs the notebooks small

# %%
log = read_log(resources.files("ehsa_jax").joinpath("data/example_log.csv"))
car = ej.sunswift_vii("table")
a = analyse(log, car)
s = a.summary
print(f"average speed {s['speed_mean_kmh']:.2f} km/h")
for c, d in s["corners"].items():
    print(c, f"v_rms {d['damper_velocity_rms_m_s']:.4f} m/s, mean power {d['power_mean_W']:.3f} W, RMS power {d['power_rms_W']:.3f} W")
print("a_wz:", {k: round(v, 3) for k, v in s["awz_m_s2"].items()})
plot_log(a, "log.png")
Image("log.png")

# %% [markdown]
# Calibrate the roughness to the measured RMS front damper velocity (the report found 6.4e-6 m^3 for its 0.0301 m/s).

# %%
target = np.mean([s["corners"][c]["damper_velocity_rms_m_s"] for c in ("FL", "FR")])
cal = ej.calibrate(car, s["speed_mean_m_s"], target, metric="damper_velocity_rms_m_s", point="front",
                   seeds=8 if QUICK else 64, duration=10.0 if QUICK else 100.0)
print(f"Gd = {cal.gd_m3:.3g} ± {cal.gd_sem_m3:.2g} m^3 (class {cal.iso_class}) in {cal.iterations} Newton steps")
p = cal.predicted
print("simulated front mean power", round(p["power_mean_W[front]"]["mean"], 3), "W; RMS power", round(p["power_rms_W[front]"]["mean"], 3), "W")
print("the report's own numbers: 0.0301 m/s, Gd 6.4e-6 m^3, '8.3 W' (an RMS of the power)")
