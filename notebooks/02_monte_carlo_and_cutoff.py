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
# # 02 Monte Carlo and the cut-off study (the report's section 7.1, Table 10)
#
# **Purpose.** Show what a Monte-Carlo estimate of the ride metrics is worth, and what the
# report's one-road-seed results mean. (1) The mean front damper power of the linear-damper
# Sunswift VII estimated from 1..N road seeds converges to its exact value (`ej.spectral`), and its
# standard error shrinks like 1/sqrt(N). (2) One seed's result, the report's kind of number, is one
# draw from a distribution: histograms of the per-seed power and maximum road-holding index xi_max.
# (3) The cut-off study of Table 10 (the largest roughness at which no constraint breaks, per speed)
# with every seed's cut-off, the probability that a constraint breaks against roughness, and the
# report's Table 10 beside ours, with why they differ (`docs/reproduction.md`).
# Units are SI (speed in m/s, shown in km/h; roughness Gd(n0) in m^3, ISO 8608 convention; power in W).

# %%
import os
import time

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Image, Markdown, display

import ehsa_jax as ej
from ehsa_jax import plots
from ehsa_jax.studies import REPORT_SPEEDS_KMH, cutoff_study, report_table10

QUICK = bool(os.environ.get("EHSA_QUICK"))  # the test suite runs the notebooks small

# %matplotlib inline
# (importing ehsa_jax.plots selects matplotlib's file-only Agg backend; the magic above restores inline figures)
T_START = time.perf_counter()
N_SEEDS = 8 if QUICK else 256           # road seeds for parts 1 and 2
DURATION = 5.0 if QUICK else 100.0      # measured s per run (after 2 s of warm-up)
speed, gd = ej.kmh(60), 48e-6           # 60 km/h; Gd(n0) = 48e-6 m^3 (class B), near the 60 km/h cut-off

# %% [markdown]
# ## 1 Monte-Carlo convergence against the exact value
#
# With linear dampers (the report's linearisation, 4550 / 6960 N s/m) the car is a linear system and
# `ej.spectral` gives the exact stationary mean damper power. `ej.simulate` gives one 100-s time
# average per road seed; the Monte-Carlo estimate from N seeds is their mean, with standard error
# s / sqrt(N) (s: the standard deviation over seeds). The quarter-car law of `CONVENTIONS.md`,
# P = pi^2 n0^2 Gd u k_t, is what a quarter car dissipates whatever its damper; in the full car the
# front corners take a little more than it (energy flows through the body from the delayed rear input).

# %%
lin = ej.sunswift_vii("linear")
res = ej.simulate(lin, speed, gd, seeds=N_SEEDS, duration=DURATION, control_variate=False)  # plain Monte Carlo
exact = ej.spectral(lin, speed, gd)
p_exact = float(np.mean(exact.metrics["power_mean_W"][:2]))              # front damper (FL = FR), W
p_law = np.pi**2 * ej.N0**2 * gd * speed * float(lin.tyre_rate_front)    # quarter-car law, W
p_seed = res.metrics["power_mean_W"][:, :2].mean(axis=1)                 # per seed: mean of FL and FR, W
n = np.arange(1, p_seed.size + 1)
run_mean = np.cumsum(p_seed) / n
with np.errstate(invalid="ignore", divide="ignore"):
    run_var = (np.cumsum(p_seed**2) - n * run_mean**2) / (n - 1)
run_sem = np.sqrt(np.maximum(run_var, 0.0) / n)                          # NaN for N = 1
s_all = float(np.std(p_seed, ddof=1))

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
ax1.fill_between(n, run_mean - 2 * run_sem, run_mean + 2 * run_sem, color="C0", alpha=0.2, label="± 2 sem")
ax1.plot(n, run_mean, "C0", label="Monte-Carlo mean of N seeds")
ax1.axhline(p_exact, color="k", label=f"exact (ej.spectral) {p_exact:.3f} W")
ax1.axhline(p_law, color="C3", ls="--", label=f"quarter-car law {p_law:.3f} W")
ax1.set_xscale("log"); ax1.set_xlabel("number of road seeds N"); ax1.set_ylabel("mean front damper power (W)")
ax1.set_title(f"linear-damper car, {speed * 3.6:.0f} km/h, Gd = {gd:.3g} m$^3$, {DURATION:.0f} s runs"); ax1.legend(fontsize=8)
ax2.loglog(n[1:], run_sem[1:], "C0", label="standard error of the mean")
ax2.loglog(n, np.abs(run_mean - p_exact), "C1", lw=0.8, label="|Monte-Carlo mean - exact|")
ax2.loglog(n, s_all / np.sqrt(n), "k--", label="s / sqrt(N)")
ax2.set_xlabel("number of road seeds N"); ax2.set_ylabel("error of the mean front damper power (W)")
ax2.legend(fontsize=8); ax2.grid(True, which="both", alpha=0.25)
plt.tight_layout(); plt.show()

print(f"exact front damper power {p_exact:.4f} W = {p_exact / p_law:.4f} x the quarter-car law ({p_law:.4f} W)")
print(f"per-seed std over {DURATION:.0f}-s runs: s = {s_all:.3f} W ({s_all / p_exact:.1%} of the mean)")
print("    N   mean (W)    sem (W)   (mean - exact) / sem")
for k in 2 ** np.arange(1, int(np.log2(p_seed.size)) + 1):
    print(f"{k:5d}  {run_mean[k - 1]:9.4f}  {run_sem[k - 1]:9.4f}  {(run_mean[k - 1] - p_exact) / run_sem[k - 1]:+8.2f}")

# %% [markdown]
# The error of the mean falls like 1/sqrt(N) (the dashed line), and the exact value stays within
# about two standard errors of the estimate as N grows (the last column): the simulator is
# unbiased, and `SimResult.sem` is the number to quote with a Monte-Carlo mean.
#
# ## 2 What one seed means
#
# The report ran one road seed. With the report's Table 6 (nonlinear) dampers, here is the
# distribution of that one-seed result over seeds, for runs of two lengths: the spread of a time
# average shrinks like 1/sqrt(run length), while the maximum xi_max grows with the run length (a
# longer run meets a rarer peak), so a one-seed pass/fail verdict depends on both the seed and the
# run length.

# %%
car = ej.sunswift_vii("table")
durations = (DURATION / 10, DURATION)
runs = {T: ej.simulate(car, speed, gd, seeds=N_SEEDS, duration=T, control_variate=False) for T in durations}
per_seed = {T: (r.metrics["power_mean_W"][:, :2].mean(axis=1), r.metrics["xi_max"].max(axis=1)) for T, r in runs.items()}
bins_p = np.histogram_bin_edges(np.concatenate([v[0] for v in per_seed.values()]), 40)   # W
bins_x = np.histogram_bin_edges(np.concatenate([v[1] for v in per_seed.values()]), 40)   # -

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
for T, (pw, xi) in per_seed.items():
    ax1.hist(pw, bins=bins_p, histtype="step", lw=1.5, density=True, label=f"{T:.0f} s runs")
    ax2.hist(xi, bins=bins_x, histtype="step", lw=1.5, density=True, label=f"{T:.0f} s runs")
    lo, hi = np.percentile(pw, [5, 95])
    print(f"{T:5.0f} s: front power {pw.mean():.3f} W, per-seed std {pw.std(ddof=1) / pw.mean():.1%} of the mean, "
          f"5-95 % {lo:.2f}-{hi:.2f} W | xi_max median {np.median(xi):.3f}, seeds with xi_max >= 1 (lift-off): {np.mean(xi >= 1):.0%}")
ax1.axvline(p_law, color="C3", ls="--", label="quarter-car law (front tyre)")
ax1.set_xlabel("front damper power of one seed, mean F v over the run (W)"); ax1.set_ylabel("probability density (1/W)")
ax1.set_title(f"Table 6 dampers, {speed * 3.6:.0f} km/h, Gd = {gd:.3g} m$^3$, {N_SEEDS} seeds"); ax1.legend(fontsize=8)
ax2.axvline(1.0, color="k", ls="--", label="xi = 1: wheel lift-off")
ax2.set_xlabel("xi_max of one seed, largest over the four corners (-)"); ax2.set_ylabel("probability density (-)")
ax2.legend(fontsize=8)
plt.tight_layout(); plt.show()

# %% [markdown]
# ## 3 The cut-off study (Table 10), seed by seed
#
# `cutoff_study` finds, for every speed and road seed, the largest Gd(n0) at which no constraint
# (xi >= 1, a_wz >= 1.6 m/s^2, stroke limits) is broken during the run, to 1 % in Gd, by a secant
# search on log margin against log Gd (about 3 simulations per seed and speed). The full run of
# this notebook uses the report's 8 speeds x 256 seeds x 100 s (the numbers of `docs/reproduction.md`);
# quick mode 3 speeds x 8 seeds x 10 s.

# %%
import matplotlib.ticker

speeds = np.array([20.0, 60.0, 140.0] if QUICK else REPORT_SPEEDS_KMH) / 3.6   # m/s
t0 = time.perf_counter()
study = cutoff_study(car, speeds, seeds=4 if QUICK else 256, duration=DURATION, progress=False)
print(f"{study.valid.sum()} of {study.valid.size} searches converged; {study.sims_per_column():.2f} simulations "
      f"per seed and speed; {time.perf_counter() - t0:.0f} s")
rows = study.summary()
u_kmh = study.speeds_m_s * 3.6
rep = {r["speed_kmh"]: r for r in report_table10()}

fig, ax = plt.subplots(figsize=(8, 5))
rng = np.random.default_rng(0)
for i, u in enumerate(u_kmh):
    g = study.gd_cutoff[i][study.valid[i]]
    ax.plot(u * np.exp(rng.uniform(-0.06, 0.06, g.size)), g, ".", ms=3, alpha=0.3, color="C0",
            label="one seed's cut-off" if i == 0 else None)
med = np.array([r["gd_cutoff_p50_m3"] for r in rows])
ax.plot(u_kmh, med, "o-", color="C0", label="median over seeds")
ax.plot(u_kmh, med[np.argmin(abs(u_kmh - 60))] * 60 / u_kmh, "C2:", label="∝ 1/u")
ur = [u for u in u_kmh if round(u, 6) in rep]
ax.plot(ur, [rep[round(u, 6)]["gd_max_m3"] for u in ur], "kx", ms=8, label="report Table 10 (as printed, eq. 13)")
ax.plot(ur, [2 * rep[round(u, 6)]["gd_max_m3"] for u in ur], "k+", ms=9, label="report x 2 (ISO 8608 convention)")
ax.set_xscale("log"); ax.set_yscale("log")
ax.set_xticks(u_kmh, [f"{u:.0f}" for u in u_kmh]); ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
ax.set_xlabel("speed u (km/h)"); ax.set_ylabel("cut-off roughness Gd(n0) (m$^3$)")
ax.set_title("largest roughness with no constraint broken, per road seed")
ax.grid(True, which="both", alpha=0.25); ax.legend(fontsize=8)
plt.show()
display(Image(plots.plot_cutoff(study.speeds_m_s, rows, "cutoff.png")))

# %% [markdown]
# The per-seed cut-offs give the probability that a constraint breaks within the run at each
# roughness directly (a seed breaks at Gd iff Gd is above its cut-off): the report's one seed is one
# point of these curves' x-spread.

# %%
roots = study.gd_root[np.isfinite(study.gd_root)]
grid = np.geomspace(roots.min() / 1.5, roots.max() * 1.5, 80)   # Gd(n0), m^3
p, lo, hi, n_used = study.break_probability(grid)
display(Image(plots.plot_break_probability(study.speeds_m_s, grid, p, lo, hi, "break_probability.png")))
for i, u in enumerate(u_kmh):
    g5, g95 = np.percentile(study.gd_root[i][study.valid[i]], [5, 95])
    print(f"{u:5.0f} km/h: P(broken) rises from 5 % at {g5:.3g} to 95 % at {g95:.3g} m^3 (x{g95 / g5:.2f} in Gd)")

# %% [markdown]
# ### Ours beside the report's Table 10
#
# Cut-off in 1e-6 m^3 (mean ± std over seeds, and the 5 / 50 / 95 % points), the constraint that
# binds, and the mean power per damper at each seed's cut-off (mean ± standard error; FL/FR
# averaged = front, RL/RR = rear); the report's values beside them (its printed Gd, and x2 for the
# ISO 8608 roughness its road had).

# %%
lines = ["| km/h | cut-off mean ± std | p5 / p50 / p95 | class | binding | front W | rear W | report Gd (x2) | report class | report front / rear W |",
         "|---:|---:|---:|:---:|:---|---:|---:|---:|:---:|---:|"]
for r in rows:
    e = r.get("report", {})
    bind = f"{r['binding']} {r['binding_fraction'][r['binding']]:.0%}" if r["binding"] else "-"
    repd = (f"{e['gd_max_m3'] * 1e6:.0f} ({e['gd_max_iso_m3'] * 1e6:.0f}) | {e['iso_class']} | "
            f"{e['power_front_W']:.2f} / {e['power_rear_W']:.2f}") if e else "- | - | -"
    lines.append(f"| {r['speed_kmh']:.0f} | {r['gd_cutoff_mean_m3'] * 1e6:.1f} ± {r['gd_cutoff_std_m3'] * 1e6:.1f} | "
                 f"{r['gd_cutoff_p5_m3'] * 1e6:.1f} / {r['gd_cutoff_p50_m3'] * 1e6:.1f} / {r['gd_cutoff_p95_m3'] * 1e6:.1f} | "
                 f"{r['iso_class']} | {bind} | {r['power_front_W']:.2f} ± {r['power_front_sem_W']:.2f} | "
                 f"{r['power_rear_W']:.2f} ± {r['power_rear_sem_W']:.2f} | {repd} |")
display(Markdown("\n".join(lines)))

front, _ = study.power_axles()
law = np.pi**2 * ej.N0**2 * study.gd_cutoff * study.speeds_m_s[:, None] * float(car.tyre_rate_front)
print(" km/h  ours/report Gd  ours/(2 x report)  front power ours/report  RMS/mean power  front power / quarter-car law")
for i, r in enumerate(rows):
    e, ok = r.get("report"), study.valid[i]
    ratio_law = np.mean(front[i][ok] / law[i][ok])
    rms = r["power_rms_front_W"] / r["power_front_W"]
    if e:
        print(f"{r['speed_kmh']:5.0f}  {r['gd_cutoff_mean_m3'] / e['gd_max_m3']:14.2f}  {r['gd_cutoff_mean_m3'] / e['gd_max_iso_m3']:17.2f}"
              f"  {r['power_front_W'] / e['power_front_W']:23.2f}  {rms:14.3f}  {ratio_law:29.3f}")

# %% [markdown]
# **Why they differ** (each factor is measured one at a time in `docs/reproduction.md`).
# What agrees: xi (wheel lift-off) is always the binding constraint, as the report found; the cut-off
# falls roughly like 1/u (the tyre-deflection variance grows like Gd u); and the power at the cut-off
# hardly depends on speed. What does not: our cut-off is about 0.55-0.65 of the report's printed Gd,
# and our power there about a third of its. The reasons:
#
# * **PSD convention.** The report's eq. (13), b = 2 pi n0 sqrt(Gd u) with unit-intensity white noise,
#   gives twice the ISO 8608 PSD: its road had 2 x its printed Gd (compare ours with the "x 2" column).
# * **Mean or RMS power.** Our power is the mean of F_d v_d, which at the cut-off is the quarter-car
#   law to a few per cent (last column). The RMS of the instantaneous power is 1.70 x larger with the
#   table dampers. The report's powers are 1.7-1.9 x the law at its printed Gd: an RMS power, or a mean
#   power on a road of 2 x that Gd. Either way, the gap in power comes from the gap in cut-off.
# * **One seed.** One seed's cut-off scatters by about ±12 % (1 sigma; the 5-95 % range above), so the
#   report's 60 km/h power peak fits within one seed's scatter. Its coarse Gd grid rounds down by up
#   to 3 %.
# * **What the report does not state.** The length of its runs (the maxima of xi grow with it: a 10 s
#   run raises the cut-off x1.37 against 100 s; part 2) and the short-wave content of its road (a
#   band-limited Simulink noise or the tyre patch lifts the wheel later: x1.1-2.6). These can account
#   for a factor 1.4-3.6; the a_wz filter, the stroke limits and a tyre that cannot pull account for
#   nothing.

# %%
print(f"notebook run time {time.perf_counter() - T_START:.0f} s ({'quick' if QUICK else 'full'} mode)")
