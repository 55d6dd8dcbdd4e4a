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
# # 01 Quickstart: one car, one road, every metric
#
# **Purpose.** Simulate the Sunswift VII solar car of the report (Table 1, Table 6 dampers) over an
# ISO 8608 class-A road at 60 km/h, look at the road and the time histories of one run, check the
# road's spectrum against ISO 8608, and read the Monte-Carlo metrics with their standard errors.
# Units are SI (speed in m/s, roughness Gd(n0) in m^3).

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import ehsa_jax as ej

QUICK = bool(os.environ.get("EHSA_QUICK"))  # the test suite runs the notebooks small

# %%
car = ej.sunswift_vii("table")
speed, gd = ej.kmh(60), ej.iso_class_gd("A")
one = ej.simulate(car, speed, gd, seeds=1, duration=5.0 if QUICK else 20.0, record=True)
rec = one.record
t = rec["t_s"]
fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
ax[0].plot(t, 1e3 * rec["zg"][0][:, 0], lw=0.7, label="road under FL")
ax[0].plot(t, 1e3 * rec["zg"][0][:, 2], lw=0.7, label="road under RL (delayed)")
ax[0].set_ylabel("road height (mm)"); ax[0].legend()
ax[1].plot(t, rec["vd"][0][:, 0], lw=0.6, label="FL"); ax[1].plot(t, rec["vd"][0][:, 2], lw=0.6, label="RL")
ax[1].set_ylabel("damper velocity (m/s)"); ax[1].legend()
ax[2].plot(t, rec["power"][0][:, 0], lw=0.6)
ax[2].set_ylabel("FL damper power (W)"); ax[2].set_xlabel("time (s)")
plt.tight_layout()

# %% [markdown]
# The road's one-sided spatial PSD, averaged over seeds, against the ISO 8608 law (the report's Fig. 14).

# %%
from ehsa_jax.plots import welch_psd

t_r, front, rear = ej.profile(np.arange(4 if QUICK else 16), speed, gd, 20.0 if QUICK else 60.0)
f, p = welch_psd(front[0].T, 1000.0, 8192)
n, g = f / speed, p.mean(0) * speed
sel = (n > 0.02) & (n < 10)
plt.loglog(n[sel], g[sel], label="generated (Welch, all seeds)")
plt.loglog(n[sel], np.asarray(ej.iso_psd(n[sel], gd)), "k--", label="ISO 8608, class A mean")
plt.xlabel("spatial frequency n (cycles/m)"); plt.ylabel("Gd(n) (m$^3$)"); plt.legend()

# %% [markdown]
# Monte Carlo: many seeds at once; every metric comes as mean and standard error over seeds.

# %%
res = ej.simulate(car, speed, gd, seeds=8 if QUICK else 128, duration=10.0 if QUICK else 100.0)
for name in ("power_mean_W", "power_rms_W", "damper_velocity_rms_m_s", "xi_rms", "awz_m_s2"):
    s = res.summary()[name]
    print(f"{name:26s}", "  ".join(f"{k} {v['mean']:.4g}±{v['sem']:.2g}" for k, v in s.items()))
print("quarter-car law (front tyre):", np.pi**2 * ej.N0**2 * gd * speed * float(car.tyre_rate_front), "W")
print("comfort at the CoG:", ej.comfort_rating(res.mean("awz_m_s2")[0]))

# %% [markdown]
# From 8 seeds `simulate` also runs, by default, the exact linear car on the same road seeds as a
# control variate (`res.inputs["control_variate"]` says so; `control_variate=False` turns it off):
# the same mean with a standard error about ten times smaller here, for about 1.4x the run time.

# %%
cv = res.control_variate
print("control variate:", res.inputs["control_variate"], "| companion c_eq (N s/m):", cv.coefficients)
for name in ("power_mean_W", "xi_rms", "awz_m_s2"):
    e = cv.estimates[name]
    print(f"{name:14s}", "  ".join(f"{k} {m:.4g}±{s:.2g} (plain ±{sp:.2g})" for k, m, s, sp
                                   in zip(cv.points(name), e["mean"], e["sem"], e["plain_sem"])))
