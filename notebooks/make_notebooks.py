"""Build the notebooks from their cells.

Run: python notebooks/make_notebooks.py [--execute] [NAME ...]; with NAMEs (file names or
their prefixes, e.g. ``02``) only those notebooks are rebuilt, else all of them.

Each notebook reads EHSA_QUICK (set by the test suite) to shrink its sizes.
"""

import sys
from pathlib import Path

import nbformat as nbf

HERE = Path(__file__).parent
SETUP = """import os
QUICK = bool(os.environ.get("EHSA_QUICK"))  # the test suite runs the notebooks small
import numpy as np
import matplotlib.pyplot as plt
import ehsa_jax as ej"""

NOTEBOOKS = {
    "01_quickstart.ipynb": [
        ("md", """# 01 Quickstart: one car, one road, every metric

**Purpose.** Simulate the Sunswift VII solar car of the report (Table 1, Table 6 dampers) over an
ISO 8608 class-A road at 60 km/h, look at the road and the time histories of one run, check the
road's spectrum against ISO 8608, and read the Monte-Carlo metrics with their standard errors.
Units are SI (speed in m/s, roughness Gd(n0) in m^3)."""),
        ("code", SETUP),
        ("code", """car = ej.sunswift_vii("table")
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
plt.tight_layout()"""),
        ("md", "The road's one-sided spatial PSD, averaged over seeds, against the ISO 8608 law (the report's Fig. 14)."),
        ("code", """from ehsa_jax.plots import welch_psd
t_r, front, rear = ej.profile(np.arange(4 if QUICK else 16), speed, gd, 20.0 if QUICK else 60.0)
f, p = welch_psd(front[0].T, 1000.0, 8192)
n, g = f / speed, p.mean(0) * speed
sel = (n > 0.02) & (n < 10)
plt.loglog(n[sel], g[sel], label="generated (Welch, all seeds)")
plt.loglog(n[sel], np.asarray(ej.iso_psd(n[sel], gd)), "k--", label="ISO 8608, class A mean")
plt.xlabel("spatial frequency n (cycles/m)"); plt.ylabel("Gd(n) (m$^3$)"); plt.legend()"""),
        ("md", "Monte Carlo: many seeds at once; every metric comes as mean and standard error over seeds."),
        ("code", """res = ej.simulate(car, speed, gd, seeds=8 if QUICK else 128, duration=10.0 if QUICK else 100.0)
for name in ("power_mean_W", "power_rms_W", "damper_velocity_rms_m_s", "xi_rms", "awz_m_s2"):
    s = res.summary()[name]
    print(f"{name:26s}", "  ".join(f"{k} {v['mean']:.4g}±{v['sem']:.2g}" for k, v in s.items()))
print("quarter-car law (front tyre):", np.pi**2 * ej.N0**2 * gd * speed * float(car.tyre_rate_front), "W")
print("comfort at the CoG:", ej.comfort_rating(res.mean("awz_m_s2")[0]))"""),
    ],
    "02_monte_carlo_and_cutoff.ipynb": [
        ("md", """# 02 Monte Carlo and the cut-off study (the report's section 7.1, Table 10)

**Purpose.** Show what a Monte-Carlo estimate of the ride metrics is worth, and what the
report's one-road-seed results mean. (1) The mean front damper power of the linear-damper
Sunswift VII estimated from 1..N road seeds converges to its exact value (`ej.spectral`), and its
standard error shrinks like 1/sqrt(N). (2) One seed's result, the report's kind of number, is one
draw from a distribution: histograms of the per-seed power and maximum road-holding index xi_max.
(3) The cut-off study of Table 10 (the largest roughness at which no constraint breaks, per speed)
with every seed's cut-off, the probability that a constraint breaks against roughness, and the
report's Table 10 beside ours, with why they differ (`docs/reproduction.md`).
Units are SI (speed in m/s, shown in km/h; roughness Gd(n0) in m^3, ISO 8608 convention; power in W)."""),
        ("code", SETUP + """
import time
from IPython.display import Image, Markdown, display
from ehsa_jax import plots
from ehsa_jax.studies import REPORT_SPEEDS_KMH, cutoff_study, report_table10
%matplotlib inline
# (importing ehsa_jax.plots selects matplotlib's file-only Agg backend; the magic above restores inline figures)
T_START = time.perf_counter()
N_SEEDS = 16 if QUICK else 256          # road seeds for parts 1 and 2
DURATION = 10.0 if QUICK else 100.0     # measured s per run (after 2 s of warm-up)
speed, gd = ej.kmh(60), 48e-6           # 60 km/h; Gd(n0) = 48e-6 m^3 (class B), near the 60 km/h cut-off"""),
        ("md", """## 1 Monte-Carlo convergence against the exact value

With linear dampers (the report's linearisation, 4550 / 6960 N s/m) the car is a linear system and
`ej.spectral` gives the exact stationary mean damper power. `ej.simulate` gives one 100-s time
average per road seed; the Monte-Carlo estimate from N seeds is their mean, with standard error
s / sqrt(N) (s: the standard deviation over seeds). The quarter-car law of `CONVENTIONS.md`,
P = pi^2 n0^2 Gd u k_t, is what a quarter car dissipates whatever its damper; in the full car the
front corners take a little more than it (energy flows through the body from the delayed rear input)."""),
        ("code", """lin = ej.sunswift_vii("linear")
res = ej.simulate(lin, speed, gd, seeds=N_SEEDS, duration=DURATION)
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
    print(f"{k:5d}  {run_mean[k - 1]:9.4f}  {run_sem[k - 1]:9.4f}  {(run_mean[k - 1] - p_exact) / run_sem[k - 1]:+8.2f}")"""),
        ("md", """The error of the mean falls like 1/sqrt(N) (the dashed line), and the exact value stays within
about two standard errors of the estimate as N grows (the last column): the simulator is
unbiased, and `SimResult.sem` is the number to quote with a Monte-Carlo mean.

## 2 What one seed means

The report ran one road seed. With the report's Table 6 (nonlinear) dampers, here is the
distribution of that one-seed result over seeds, for runs of two lengths: the spread of a time
average shrinks like 1/sqrt(run length), while the maximum xi_max grows with the run length (a
longer run meets a rarer peak), so a one-seed pass/fail verdict depends on both the seed and the
run length."""),
        ("code", """car = ej.sunswift_vii("table")
durations = (DURATION / 10, DURATION)
runs = {T: ej.simulate(car, speed, gd, seeds=N_SEEDS, duration=T) for T in durations}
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
plt.tight_layout(); plt.show()"""),
        ("md", """## 3 The cut-off study (Table 10), seed by seed

`cutoff_study` finds, for every speed and road seed, the largest Gd(n0) at which no constraint
(xi >= 1, a_wz >= 1.6 m/s^2, stroke limits) is broken during the run, to 1 % in Gd, by a secant
search on log margin against log Gd (about 3 simulations per seed and speed). The full run of
this notebook uses the report's 8 speeds x 256 seeds x 100 s (the numbers of `docs/reproduction.md`);
quick mode 3 speeds x 8 seeds x 10 s."""),
        ("code", """import matplotlib.ticker
speeds = np.array([20.0, 60.0, 140.0] if QUICK else REPORT_SPEEDS_KMH) / 3.6   # m/s
t0 = time.perf_counter()
study = cutoff_study(car, speeds, seeds=8 if QUICK else 256, duration=DURATION, progress=False)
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
display(Image(plots.plot_cutoff(study.speeds_m_s, rows, "cutoff.png")))"""),
        ("md", """The per-seed cut-offs give the probability that a constraint breaks within the run at each
roughness directly (a seed breaks at Gd iff Gd is above its cut-off): the report's one seed is one
point of these curves' x-spread."""),
        ("code", """roots = study.gd_root[np.isfinite(study.gd_root)]
grid = np.geomspace(roots.min() / 1.5, roots.max() * 1.5, 80)   # Gd(n0), m^3
p, lo, hi, n_used = study.break_probability(grid)
display(Image(plots.plot_break_probability(study.speeds_m_s, grid, p, lo, hi, "break_probability.png")))
for i, u in enumerate(u_kmh):
    g5, g95 = np.percentile(study.gd_root[i][study.valid[i]], [5, 95])
    print(f"{u:5.0f} km/h: P(broken) rises from 5 % at {g5:.3g} to 95 % at {g95:.3g} m^3 (x{g95 / g5:.2f} in Gd)")"""),
        ("md", """### Ours beside the report's Table 10

Cut-off in 1e-6 m^3 (mean ± std over seeds, and the 5 / 50 / 95 % points), the constraint that
binds, and the mean power per damper at each seed's cut-off (mean ± standard error; FL/FR
averaged = front, RL/RR = rear); the report's values beside them (its printed Gd, and x2 for the
ISO 8608 roughness its road had)."""),
        ("code", """lines = ["| km/h | cut-off mean ± std | p5 / p50 / p95 | class | binding | front W | rear W | report Gd (x2) | report class | report front / rear W |",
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
display(Markdown("\\n".join(lines)))

front, _ = study.power_axles()
law = np.pi**2 * ej.N0**2 * study.gd_cutoff * study.speeds_m_s[:, None] * float(car.tyre_rate_front)
print(" km/h  ours/report Gd  ours/(2 x report)  front power ours/report  RMS/mean power  front power / quarter-car law")
for i, r in enumerate(rows):
    e, ok = r.get("report"), study.valid[i]
    ratio_law = np.mean(front[i][ok] / law[i][ok])
    rms = r["power_rms_front_W"] / r["power_front_W"]
    if e:
        print(f"{r['speed_kmh']:5.0f}  {r['gd_cutoff_mean_m3'] / e['gd_max_m3']:14.2f}  {r['gd_cutoff_mean_m3'] / e['gd_max_iso_m3']:17.2f}"
              f"  {r['power_front_W'] / e['power_front_W']:23.2f}  {rms:14.3f}  {ratio_law:29.3f}")"""),
        ("md", """**Why they differ** (each factor is measured one at a time in `docs/reproduction.md`).
What agrees: xi (wheel lift-off) is always the binding constraint, as the report found; the cut-off
falls roughly like 1/u (the tyre-deflection variance grows like Gd u); and the power at the cut-off
hardly depends on speed. What does not: our cut-off is about 0.55-0.65 of the report's printed Gd,
and our power there about a third of its. The reasons:

* **PSD convention.** The report's eq. (13), b = 2 pi n0 sqrt(Gd u) with unit-intensity white noise,
  gives twice the ISO 8608 PSD: its road had 2 x its printed Gd (compare ours with the "x 2" column).
* **Mean or RMS power.** Our power is the mean of F_d v_d, which at the cut-off is the quarter-car
  law to a few per cent (last column). The RMS of the instantaneous power is 1.70 x larger with the
  table dampers. The report's powers are 1.7-1.9 x the law at its printed Gd: an RMS power, or a mean
  power on a road of 2 x that Gd. Either way, the gap in power comes from the gap in cut-off.
* **One seed.** One seed's cut-off scatters by about ±12 % (1 sigma; the 5-95 % range above), so the
  report's 60 km/h power peak fits within one seed's scatter. Its coarse Gd grid rounds down by up
  to 3 %.
* **What the report does not state.** The length of its runs (the maxima of xi grow with it: a 10 s
  run raises the cut-off x1.37 against 100 s; part 2) and the short-wave content of its road (a
  band-limited Simulink noise or the tyre patch lifts the wheel later: x1.1-2.6). These can account
  for a factor 1.4-3.6; the a_wz filter, the stroke limits and a tyre that cannot pull account for
  nothing."""),
        ("code", """print(f"notebook run time {time.perf_counter() - T_START:.0f} s ({'quick' if QUICK else 'full'} mode)")"""),
    ],
    "03_gradients_vs_sweeps.ipynb": [
        ("md", """# 03 Sensitivities by jax.grad against the report's one-at-a-time sweeps (section 7.2, Figs. 23-27)

**Purpose.** The report's section 7.2 studied the sensitivity of the harvestable power, the
road-holding index xi and the weighted body acceleration a_wz by changing one parameter at a time
(Figs. 23-27, one road seed each). Here (1) one reverse-mode AD pass through the Monte-Carlo
simulator (`ej.sensitivity`) gives the elasticities E = d ln(metric) / d ln(parameter) of every
metric with respect to every parameter at once, with standard errors over road seeds; (2) the
report's five sweeps (`REPORT_SWEEPS`, `ej.one_at_a_time`) are redone on common road seeds with the
AD tangent lines 1 + E (f - 1) drawn on them; (3) the ratios the report quotes (`REPORT_QUOTES`)
are set beside ours and the differences discussed; (4) for the linear-damper car the Monte-Carlo AD
elasticities are checked against the exact frequency-domain gradients (`jax.grad` of
`ej.spectral_metrics`); (5) the cost of a sensitivity call against a plain simulation.
Sunswift VII, Table 6 dampers, 60 km/h, ISO 8608 class B (Gd(n0) = 64e-6 m^3). Units are SI;
elasticities and ratios are dimensionless."""),
        ("code", SETUP + """
import time
import jax
import jax.numpy as jnp
from IPython.display import Markdown, display
from ehsa_jax.gradients import REPORT_QUOTES, REPORT_SWEEPS
if QUICK:  # the test suite's small runs: compile fast (XLA optimisations off), the runs are short anyway
    jax.config.update("jax_disable_most_optimizations", True)
T_START = time.perf_counter()
N_SEEDS = 4 if QUICK else 16            # road seeds, shared by every run (common random numbers)
DURATION = 2.0 if QUICK else 10.0       # measured s per run (after 2 s of warm-up)
METRICS = ("power_mean_W", "power_rms_W", "xi_rms", "awz_m_s2")
speed, gd = ej.kmh(60), ej.iso_class_gd("B")   # 60 km/h; Gd(n0) = 64e-6 m^3
car = ej.sunswift_vii("table")
lin = ej.sunswift_vii("linear")
run_kw = dict(metrics=METRICS, seeds=N_SEEDS, duration=DURATION)"""),
        ("md", """## 1 Every elasticity from one AD pass

`ej.sensitivity` differentiates each road seed's metrics with respect to the log of every parameter
(the vehicle's physical leaves, the whole force scale of each damper table, and the road's speed and
roughness): E = mean_s(dm_s / d ln p) / mean_s(m_s), with a delta-method standard error over seeds.
Reverse mode costs one backward pass per output (here 9: mean and RMS power, xi at each axle,
a_wz at the CoG and above each axle), whatever the number of parameters (19)."""),
        ("code", """sens = ej.sensitivity(car, speed, gd, **run_kw)
print(f"{N_SEEDS} seeds x {DURATION:.0f} s, {sens.mode} mode, {sens.seconds:.1f} s including compilation, "
      f"{int(sens.failed.sum())} failed seeds")
print(sens.table())"""),
        ("code", """E, S = sens.elasticity, sens.elasticity_sem
names = list(sens.parameters)
panels = [("power_mean_W", ("front", "rear"), "mean damper power"), ("xi_rms", ("front", "rear"), "RMS road-holding index xi"),
          ("awz_m_s2", ("CoG", "front", "rear"), "a_wz (ISO 2631 weighted RMS)")]
y = np.arange(len(names))
fig, ax = plt.subplots(1, 3, figsize=(15, 7), sharey=True)
for a, (metric, points, title) in zip(ax, panels):
    h = 0.8 / len(points)
    for k, pt in enumerate(points):
        o = sens.index(metric, pt)
        a.barh(y + (k - (len(points) - 1) / 2) * h, E[o], h, xerr=2 * S[o], label=pt, capsize=1.5)
    a.axvline(0, color="k", lw=0.6); a.set_title(title); a.grid(True, axis="x", alpha=0.3)
    a.set_xlabel("elasticity d ln(metric) / d ln(parameter) (-)"); a.legend(fontsize=8)
ax[0].set_yticks(y, names); ax[0].invert_yaxis()
fig.suptitle(f"Table 6 dampers, {speed * 3.6:.0f} km/h, Gd = {gd:.3g} m$^3$, {N_SEEDS} seeds x {DURATION:.0f} s (error bars ± 2 sem)")
plt.tight_layout(); plt.show()
for pt in ("front", "rear"):
    e, se = sens.of("power_mean_W", pt, f"tyre_rate_{pt}")
    print(f"d ln P[{pt}] / d ln k_t,{pt} = {e:.3f} ± {se:.3f} (quarter-car law: 1); "
          f"d ln P[{pt}] / d ln Gd = {sens.of('power_mean_W', pt, 'gd')[0]:.3f} (law: 1)")"""),
        ("md", """## 2 The report's sweeps with the AD tangents

`ej.one_at_a_time` scales one parameter by each factor of the report's sweep, every factor and seed
in one vectorised simulation on the same road seeds, and returns the ratio of each seed-averaged
metric to its value at factor 1 with a paired standard error. The dashed lines are the tangents
1 + E (f - 1) from the elasticities of section 1 (the same seeds and run length; Fig. 27, a sweep
of the linear front damper, uses the linear-damper car, whose sensitivity is computed here too).
Power is the mean of F v (solid) and the RMS of the instantaneous power F v (dotted, no tangent);
a_wz is taken above each axle, as in the report's figures. Quick mode sweeps three factors."""),
        ("code", """sens_lin = ej.sensitivity(lin, speed, gd, **run_kw)
print(f"linear-damper car: {sens_lin.seconds:.1f} s including compilation")
QUICK_FACTORS = {"fig23": (0.6, 1.0, 1.4), "fig24": (0.4, 1.0, 1.6), "fig25": (0.67, 1.0, 1.4),
                 "fig26": (0.7, 1.0, 2.0), "fig27": (0.6, 1.0, 1.4)}
sweeps, slopes = {}, {}
t0 = time.perf_counter()
for fig, sw in REPORT_SWEEPS.items():
    factors = QUICK_FACTORS[fig] if QUICK else sw["factors"]
    # 0.4 x the front unsprung mass raises the wheel-hop mode beyond RK4's stable range at dt = 1 ms
    dt = 5e-4 if fig == "fig26" and min(factors) < 0.5 else 1e-3
    vehicle, src = (lin, sens_lin) if sw["damper"] == "linear" else (car, sens)
    sweeps[fig] = ej.one_at_a_time(vehicle, sw["parameter"], speed, gd, factors=factors, gradient=False, dt=dt, **run_kw)
    slopes[fig] = {out: src.of(*out, sw["parameter"]) for out in src.outputs}   # (E, sem) at factor 1
print(f"five sweeps: {time.perf_counter() - t0:.1f} s")

quoted = {}
for fig, f, metric, point, r in REPORT_QUOTES:
    quoted.setdefault(fig, []).append((f, metric, point, r))
colours = {"power_mean_W": "C0", "xi_rms": "C1", "awz_m_s2": "C2"}
labels = {"power_mean_W": "mean power", "xi_rms": "xi_rms", "awz_m_s2": "a_wz above the axle"}
fig_, axs = plt.subplots(len(sweeps), 2, figsize=(12, 3.6 * len(sweeps)))
for row, (fig, res) in zip(axs, sweeps.items()):
    sw = REPORT_SWEEPS[fig]
    f = res.factors
    ft = np.array([f.min(), f.max()])
    for a, pt in zip(row, ("front", "rear")):
        for metric, c in colours.items():
            o = res.outputs.index((metric, pt))
            a.errorbar(f, res.ratio[:, o], 2 * res.ratio_sem[:, o], fmt="o-", color=c, ms=4, capsize=2, label=labels[metric])
            e = slopes[fig][(metric, pt)][0]
            a.plot(ft, 1 + e * (ft - 1), "--", color=c, lw=1, label=f"tangent, E = {e:+.3f}")
        o = res.outputs.index(("power_rms_W", pt))
        a.plot(f, res.ratio[:, o], ":", color="C0", marker=".", label="RMS power")
        if pt == "front":
            for fq, metric, point, r in quoted.get(fig, []):
                a.plot(fq, r, "x", color=colours[metric], ms=10, mew=2.5, label=f"report: {labels[metric]}")
        a.axhline(1, color="k", lw=0.5); a.grid(True, alpha=0.3)
        a.set_xlabel(f"{sw['parameter']} / nominal (-)"); a.set_ylabel("metric / nominal (-)")
        a.set_title(f"{fig}: {sw['parameter']} ({sw['damper']} dampers), {pt} axle")
        a.legend(fontsize=7, ncol=2)
plt.tight_layout(); plt.show()"""),
        ("md", """## 3 The report's quoted ratios beside ours

Our ratio (mean over seeds, ± paired standard error), the AD tangent's prediction 1 + E (f - 1) and
the power-law extrapolation f^E (the tangent in log-log axes, better for large steps of a metric
that scales like a power of the parameter, e.g. ~1/mass), and the report's number (one seed, an
unstated run length, its Simulink model). The last column gives, for power, the ratio of the RMS
of the instantaneous power (the report's "RMS harvestable power" may be either) and, for a_wz,
the ratio at the CoG instead of above the axle (the report does not say where its a_wz was taken)."""),
        ("code", """lines = ["| Fig. | parameter | factor f | metric [point] | report | ours ± sem | tangent 1 + E (f - 1) | power law f^E | "
         "ours, RMS power / a_wz at the CoG |", "|---|---|---:|---|---:|---:|---:|---:|---:|"]
rows = []
for fig, f, metric, point, r in REPORT_QUOTES:
    res = sweeps[fig]
    if not np.any(np.isclose(res.factors, f)):
        continue
    ours, sem = res.at(f, metric, point)
    e = slopes[fig][(metric, point)][0]
    other = {"power_mean_W": ("power_rms_W", point), "awz_m_s2": ("awz_m_s2", "CoG")}.get((metric))
    alt = f"{res.at(f, *other)[0]:.3f}" if other else "-"
    rows.append((fig, f, metric, point, r, ours, sem, 1 + e * (f - 1)))
    lines.append(f"| {fig[3:]} | {REPORT_SWEEPS[fig]['parameter']} | {f:g} | {metric} [{point}] | {r:.3f} | "
                 f"{ours:.3f} ± {sem:.3f} | {1 + e * (f - 1):.3f} | {f**e:.3f} | {alt} |")
display(Markdown("\\n".join(lines)))
for fig, f, metric, point, r, ours, sem, tan in rows:
    print(f"{fig} x{f:<4g} {metric:13s} {point:5s}: report change {r - 1:+7.1%}, ours {ours - 1:+7.1%} ± {sem:.1%}")
f27 = sweeps["fig27"].factors.max()
print(f"fig27, front damping x{f27:g}: rear mean power {sweeps['fig27'].at(f27, 'power_mean_W', 'rear')[0] - 1:+.1%}, "
      f"front {sweeps['fig27'].at(f27, 'power_mean_W', 'front')[0] - 1:+.1%} (E rear = {slopes['fig27'][('power_mean_W', 'rear')][0]:+.3f})")
e, _ = sens.of("power_mean_W", "front", "tyre_rate_front")
print(f"the report's +32 % at 1.4 x k_t is an elasticity ln 1.32 / ln 1.4 = {np.log(1.32) / np.log(1.4):.3f}; ours {e:.3f}")"""),
        ("md", """**Why they differ.** (Numbers from the full run of this notebook: 16 seeds x 10 s.)

* **Tyre rate (Fig. 23).** Our front mean power has elasticity 0.96 ± 0.01 with respect to the
  front tyre rate (0.99 exactly for the linear-damper car, section 4), close to the quarter-car law
  P = pi^2 n0^2 Gd u k_t (elasticity 1): a 1.4x tyre rate gives +38 % power where the report
  found +32 %, which is an elasticity of 0.83. P is nearly linear in k_t, so the tangent holds over
  the whole sweep. xi_rms and a_wz rise with the tyre rate as in the report, a little more (+20 %
  against +16 %, +7 % against +5 %), and the rear axle hardly feels the front tyre (as reported).
* **Rear tyre (Fig. 24).** A rear tyre at 0.4x changes the front power and xi by less than 1 %
  here (E of the front power with respect to the rear tyre rate is -0.03); the report quoted -4 %
  and -3 %. The coupling through the body that the report invokes exists but is weak.
* **Body mass (Fig. 25).** xi and a_wz at the CoG scale almost like 1/mass (elasticities -0.95 and
  -1.09): for the empty car (0.67x) we find +46 % xi and +50 % a_wz at the CoG, the report's +45 %
  and +49 %. Above the front axle, where `REPORT_QUOTES` takes a_wz, it changes by only +5 %,
  because there the body's pitch and roll dominate a_wz and the sweep keeps their inertias
  nominal: the report's a_wz is most likely the heave (CoG) value. For such a power law the
  tangent 1 + E (f - 1) is poor at f = 0.67 (1.31 for xi) and f^E is close (1.46).
* **Front unsprung mass (Fig. 26).** Doubling it lowers our front power by 1 % (the law: 0); the
  report found +4.2 %. xi_rms rises +2.8 % where the report quoted +0.1 %, a_wz above the axle
  +2.6 % against +5.3 %. These are few-per-cent effects, the size of the differences between
  one seed's and another's sweep, and of the model differences below.
* **Damping (Fig. 27, linear dampers).** The front power is nearly independent of the front
  damping (-2.7 % at 1.4x; report -2 %), as the quarter-car law says, while the rear power rises
  with it (energy passes to the rear through the body), as the report noted, though modestly here.
* **One seed, and the model.** Each of the report's curves is one road seed: the common seed makes
  a curve smooth, but its level and slope carry that seed's scatter, a few per cent in a short run.
  Our paired standard errors are those of 16 seeds. A difference of a few per cent on a 1-5 %
  effect is within what one seed can do; +32 % against +38 % in the tyre sweep is more than that and
  points to the model. The report's eq. (13) road (2x the ISO 8608 PSD) and an RMS rather than a
  mean power (the last column: +40 %) scale the metrics but hardly their ratios, so they do not
  explain it; its band-limited Simulink noise, which cuts the short waves that load the tyre, may."""),
        ("md", """## 4 Monte-Carlo AD against the exact gradients (linear dampers)

With linear dampers the car is a linear system, and `ej.spectral_metrics` gives its exact
stationary metrics as a differentiable JAX function: forward-mode AD of its log outputs (reduced to the
same axle points) gives the exact elasticities (`jax.jacfwd`: every output's gradient, each row
what `jax.grad` of that output gives), to set beside the Monte-Carlo AD estimates of
section 2's `sens_lin`. The two should agree within a few standard errors (the Monte-Carlo ones
come from a finite number of finite-length runs; the rms of a Gaussian power is sqrt(3) x its
mean, so the RMS-power row of the spectral engine is exact too)."""),
        ("code", """def axle(x, metric, point):
    off = 1 if metric == "awz_m_s2" else 0    # a_wz: the CoG, then the corners FL, FR, RL, RR
    return {"CoG": lambda: x[0], "front": lambda: 0.5 * (x[off] + x[off + 1]), "rear": lambda: 0.5 * (x[off + 2] + x[off + 3])}[point]()

def log_outputs(vehicle, u, g):
    m = ej.spectral_metrics(vehicle, u, g)
    return jnp.log(jnp.stack([axle(m[metric], metric, point) for metric, point in sens_lin.outputs]))

t0 = time.perf_counter()
with jax.enable_x64(True):
    lin64 = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), lin)
    d_car, d_u, d_g = jax.jit(jax.jacfwd(log_outputs, argnums=(0, 1, 2)))(lin64, jnp.float64(speed), jnp.float64(gd))
    path_leaves = jax.tree_util.tree_flatten_with_path(d_car)[0]
    grads = {".".join(str(getattr(k, "name", k)) for k in path): np.asarray(v) for path, v in path_leaves}
    values = {".".join(str(getattr(k, "name", k)) for k in path): float(v) for path, v in jax.tree_util.tree_flatten_with_path(lin64)[0]}
    grads["speed"], values["speed"] = np.asarray(d_u), float(speed)
    grads["gd"], values["gd"] = np.asarray(d_g), float(gd)
E_exact = np.stack([grads[p] * values[p] for p in sens_lin.parameters], axis=1)   # (outputs, parameters): d ln M / d ln p
print(f"exact elasticities by jax.jacfwd of spectral_metrics: {time.perf_counter() - t0:.1f} s including compilation")

E_mc, S_mc = sens_lin.elasticity, sens_lin.elasticity_sem
identity = S_mc < 1e-5 * np.maximum(np.abs(E_mc), 1.0)   # exact in every seed (d ln P / d ln Gd = 1, ...): no scatter to compare with
z = np.where(identity, np.nan, (E_mc - E_exact) / np.where(identity, 1.0, S_mc))
show = [("power_mean_W", "front"), ("power_mean_W", "rear"), ("xi_rms", "front"), ("awz_m_s2", "CoG")]
head = "| parameter | " + " | ".join(f"{m} [{p}]: MC ± sem / exact" for m, p in show) + " |"
lines = [head, "|---|" + "---:|" * len(show)]
for j, p in enumerate(sens_lin.parameters):
    cells = []
    for m, pt in show:
        o = sens_lin.index(m, pt)
        cells.append(f"{E_mc[o, j]:+.3f} ± {S_mc[o, j]:.3f} / **{E_exact[o, j]:+.3f}**")
    lines.append(f"| {p} | " + " | ".join(cells) + " |")
display(Markdown("\\n".join(lines)))

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
for o, (m, pt) in enumerate(sens_lin.outputs):
    ax1.errorbar(E_exact[o], E_mc[o], 2 * S_mc[o], fmt="o", ms=3, capsize=1.5, label=f"{m} [{pt}]")
lim = np.array([E_exact.min(), E_exact.max()]) * 1.1
ax1.plot(lim, lim, "k-", lw=0.6)
ax1.set_xlabel("exact elasticity, AD of spectral_metrics (-)"); ax1.set_ylabel("Monte-Carlo AD elasticity ± 2 sem (-)")
ax1.set_title(f"linear dampers, all {len(sens_lin.parameters)} parameters x {len(sens_lin.outputs)} outputs"); ax1.legend(fontsize=7)
ax2.hist(z[~identity], bins=30, density=True, alpha=0.6, label="(MC - exact) / sem")
zz = np.linspace(-4, 4, 200)
ax2.plot(zz, np.exp(-zz**2 / 2) / np.sqrt(2 * np.pi), "k", label="standard normal")
ax2.set_xlabel("(MC - exact) / sem (-)"); ax2.set_ylabel("probability density (-)"); ax2.legend(fontsize=8)
plt.tight_layout(); plt.show()
pairs = [f"{sens_lin.outputs[o][0]}[{sens_lin.outputs[o][1]}]/{sens_lin.parameters[j]}" for o, j in zip(*np.nonzero(identity))]
print(f"{len(pairs)} elasticities are the same in every seed (no scatter), largest |MC - exact| among them "
      f"{np.max(np.abs(E_mc - E_exact)[identity], initial=0.0):.1e}: {', '.join(pairs)}")
print(f"|MC - exact| <= 3 sem for {np.mean(np.abs(z[~identity]) <= 3):.0%} of the other {int((~identity).sum())} elasticities; "
      f"median |MC - exact| = {np.median(np.abs(E_mc - E_exact)):.4f}, largest {np.max(np.abs(E_mc - E_exact)):.3f} "
      f"({sens_lin.outputs[np.unravel_index(np.argmax(np.abs(E_mc - E_exact)), z.shape)[0]]}, "
      f"{sens_lin.parameters[np.unravel_index(np.argmax(np.abs(E_mc - E_exact)), z.shape)[1]]})")
o, j = sens_lin.index("power_mean_W", "front"), sens_lin.parameters.index("tyre_rate_front")
print(f"d ln P[front] / d ln k_t,front: MC {E_mc[o, j]:.4f} ± {S_mc[o, j]:.4f}, exact {E_exact[o, j]:.4f} (quarter-car law 1)")"""),
        ("md", """## 5 What a sensitivity costs

One `ej.sensitivity` call (all parameters x all outputs, per seed) against one `ej.simulate` of the
same seeds and run length, both after compilation (the second call of each). Central finite
differences would need 2 simulations per parameter (38 here), and would not be per seed."""),
        ("code", """t0 = time.perf_counter()
again = ej.sensitivity(car, speed, gd, **run_kw)
t_sens = time.perf_counter() - t0
ej.simulate(car, speed, gd, seeds=N_SEEDS, duration=DURATION)                 # compiles
t0 = time.perf_counter()
sim = ej.simulate(car, speed, gd, seeds=N_SEEDS, duration=DURATION)
t_sim = time.perf_counter() - t0
n_p, n_o = len(sens.parameters), len(sens.outputs)
print(f"one sensitivity ({sens.mode} mode, {n_p} parameters x {n_o} outputs per seed, {N_SEEDS} seeds x {DURATION:.0f} s): {t_sens:.2f} s "
      f"(first call, with compilation: {sens.seconds:.1f} s)")
print(f"one simulate of the same seeds: {t_sim:.3f} s -> a sensitivity costs {t_sens / t_sim:.0f} simulations, "
      f"{t_sens / t_sim / n_o:.1f} per output; central differences would cost {2 * n_p} simulations")
print(f"second call reproduces the first: largest elasticity difference {np.max(np.abs(again.elasticity - sens.elasticity)):.1e}")
print(f"the same values: mean front power {sim.mean('power_mean_W')[:2].mean():.4f} W (simulate) vs "
      f"{sens.mean[sens.index('power_mean_W', 'front')]:.4f} W (sensitivity)")"""),
        ("md", """On a small run like this one (2 shared CPU cores), one reverse-mode sensitivity costs some 50-70
plain simulations, about 6 per output, which is more than central differences of all 19 parameters
would. What it buys: exact derivatives of the sample-average metrics (no step size to choose, no
truncation error, no trouble at the kink where the rear road delay crosses a whole number of time
steps as the speed changes), per seed (so standard errors of the elasticities come free), and a cost
set by the number of outputs rather than of parameters (a vehicle with more parameters, or per-corner
parameters, costs the same). For a few parameters `mode="forward"` costs one tangent each, and for
linear dampers the spectral engine gives the exact stationary gradients in some 60 ms once compiled
(`benchmarks/RESULTS.md`)."""),
        ("code", """print(f"notebook run time {time.perf_counter() - T_START:.0f} s ({'quick' if QUICK else 'full'} mode)")"""),
    ],
    "04_calibration_and_logged_data.ipynb": [
        ("md", """# 04 Calibration and logged-data analysis (the report's section 8)

**Purpose.** Analyse a logged run the way the report did (potentiometer stroke -> damper
velocity -> force and power from the Table 6 map, histograms, ISO 2631 a_wz), then find the road
roughness at which the simulator reproduces the measured RMS damper velocity at the measured
speed (section 8.3) and compare the simulated power there. The log used here is the synthetic
example shipped with the package (made by the simulator at 55.44 km/h with sensor noise); use
your own CSV in the documented format (`docs/logged_data.md`)."""),
        ("code", SETUP + "\nfrom importlib import resources\nimport ehsa_jax.measured as M"),
        ("code", """log = M.read_log(resources.files("ehsa_jax").joinpath("data/example_log.csv"))
car = ej.sunswift_vii("table")
a = M.analyse(log, car)
s = a.summary
print(f"average speed {s['speed_mean_kmh']:.2f} km/h")
for c, d in s["corners"].items():
    print(c, f"v_rms {d['damper_velocity_rms_m_s']:.4f} m/s, mean power {d['power_mean_W']:.3f} W, RMS power {d['power_rms_W']:.3f} W")
print("a_wz:", {k: round(v, 3) for k, v in s["awz_m_s2"].items()})
from ehsa_jax.plots import plot_log
plot_log(a, "log.png")
from IPython.display import Image; Image("log.png")"""),
        ("md", "Calibrate the roughness to the measured RMS front damper velocity (the report found 6.4e-6 m^3 for its 0.0301 m/s)."),
        ("code", """target = np.mean([s["corners"][c]["damper_velocity_rms_m_s"] for c in ("FL", "FR")])
cal = ej.calibrate(car, s["speed_mean_m_s"], target, metric="damper_velocity_rms_m_s", point="front",
                   seeds=8 if QUICK else 64, duration=10.0 if QUICK else 100.0)
print(f"Gd = {cal.gd_m3:.3g} ± {cal.gd_sem_m3:.2g} m^3 (class {cal.iso_class}) in {cal.iterations} Newton steps")
p = cal.predicted
print("simulated front mean power", round(p["power_mean_W[front]"]["mean"], 3), "W; RMS power", round(p["power_rms_W[front]"]["mean"], 3), "W")
print("the report's own numbers: 0.0301 m/s, Gd 6.4e-6 m^3, '8.3 W' (an RMS of the power)")"""),
    ],
    "05_ehsa_design.ipynb": [
        ("md", """# 05 EHSA design: the generator's load resistance and transmission ratio

**Purpose.** Choose the external load resistance Re of the energy-harvesting shock absorbers
(EHSA: a rotary permanent-magnet generator behind a ball screw, `damper="ehsa"`), and then its
transmission ratio too, to maximise the electrical power delivered to the loads of the Sunswift VII
at 60 km/h on an ISO 8608 class-B road, subject to a ride-comfort limit (ISO 2631 weighted RMS
vertical acceleration a_wz at the CoG) and a road-holding limit (RMS road-holding index xi_rms at
each axle). (1) The generator damper and its low-speed damping coefficient; (2) the resistance
scan and the optimum from `ej.optimise_ehsa` (a log-barrier BFGS on AD gradients through the
simulator); (3) the same with the transmission ratio free; (4) the physics of why the optimum is
where it is. Units are SI (ohm, rad/m, N s/m, W, m/s^2; xi is dimensionless)."""),
        ("code", SETUP + """
import time
from IPython.display import Markdown, display
T_START = time.perf_counter()
N_SEEDS = 2 if QUICK else 4             # road seeds shared by every evaluation (common random numbers)
DURATION = 4.0 if QUICK else 10.0       # measured s per run (after 2 s of warm-up)
N_SCAN = 6 if QUICK else 16             # external resistances scanned, 0.05-20 ohm (log spaced)
BARRIER = (1e-2,) if QUICK else (1e-2, 1e-3, 1e-4)   # log-barrier weights, decreasing
MAX_STEPS = 8 if QUICK else 60          # BFGS steps per barrier weight
AWZ_LIMIT = ej.COMFORT_LIMIT_M_S2       # 1.6 m/s^2, the report's comfort limit (a_wz at the CoG)
XI_RMS_MAX = 0.25                       # RMS road-holding index at each axle (the default 1/3 would not bind below 20 ohm)
speed, gd = ej.kmh(60), ej.iso_class_gd("B")   # 60 km/h; Gd(n0) = 64e-6 m^3
ehsa = ej.sunswift_vii("ehsa")
design_kw = dict(seeds=N_SEEDS, duration=DURATION, n_scan=N_SCAN, barrier=BARRIER, max_steps=MAX_STEPS,
                 awz_limit=AWZ_LIMIT, xi_rms_max=XI_RMS_MAX)"""),
        ("md", """## 1 The generator damper

The damper velocity v turns the rotor at Omega = r v (r: transmission ratio, rad/m; a ball screw
of lead l has r = 2 pi / l). The generator torque is T = Kt Ke Omega / (R (1 + (p Omega L / R)^2))
(the report's eq. (1); R = Ri + Re the circuit resistance, L its inductance, p the pole pairs) and
the transmission has efficiency eta, so the damper force is F = r T / eta. At low speed this is
viscous, F = c v with

    c = r^2 Kt Ke / (R eta),

and of the mechanical power F v the load Re receives the fraction eta Re / (Ri + Re) (the rest
heats the winding and the transmission). The package's Sunswift generator damper has Re chosen so
that c equals the report's linear dampers (4550 / 6960 N s/m)."""),
        ("code", """rows = ["| quantity | symbol | front | rear | unit |", "|---|:---:|---:|---:|:---|"]
fields = [("torque constant", "Kt", "torque_constant", "N m/A"), ("EMF constant", "Ke", "emf_constant", "V s/rad"),
          ("internal resistance", "Ri", "internal_resistance", "ohm"), ("external resistance", "Re", "external_resistance", "ohm"),
          ("inductance", "L", "inductance", "H"), ("pole pairs", "p", "pole_pairs", "-"),
          ("transmission ratio", "r", "transmission_ratio", "rad/m"), ("transmission efficiency", "eta", "efficiency", "-")]
dampers = {"front": ehsa.damper_front, "rear": ehsa.damper_rear}
for name, sym, attr, unit in fields:
    rows.append(f"| {name} | {sym} | " + " | ".join(f"{float(getattr(d, attr)):.4g}" for d in dampers.values()) + f" | {unit} |")
def coefficient(d, re=None, ratio=None):
    \"\"\"Low-speed damping coefficient r^2 Kt Ke / ((Ri + Re) eta), N s/m at the damper.\"\"\"
    re = float(d.external_resistance) if re is None else re
    ratio = float(d.transmission_ratio) if ratio is None else ratio
    return ratio**2 * float(d.torque_constant) * float(d.emf_constant) / ((float(d.internal_resistance) + re) * float(d.efficiency))
def load_fraction(d, re):
    return float(d.efficiency) * re / (float(d.internal_resistance) + re)
rows.append("| ball-screw lead 2 pi / r | l | " + " | ".join(f"{2e3 * np.pi / float(d.transmission_ratio):.4g}" for d in dampers.values()) + " | mm |")
rows.append("| low-speed coefficient r^2 Kt Ke / (R eta) | c | " + " | ".join(f"{coefficient(d):.0f}" for d in dampers.values()) + " | N s/m |")
rows.append("| load fraction eta Re / (Ri + Re) | - | " + " | ".join(f"{float(d.load_fraction()):.3f}" for d in dampers.values()) + " | - |")
display(Markdown("\\n".join(rows)))
for ax, d in dampers.items():
    assert np.isclose(coefficient(d), float(d.low_speed_coefficient), rtol=1e-5)   # the package's own formula

re = np.geomspace(0.05, 20.0, 200)   # ohm
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4))
d0 = ehsa.damper_front   # front and rear have the same generator and ball screw; only Re differs
ax1.loglog(re, [coefficient(d0, r) for r in re], "k", label=f"front and rear, r = {float(d0.transmission_ratio):.0f} rad/m")
for k, (ax, d) in enumerate(dampers.items()):
    ax1.plot(float(d.external_resistance), coefficient(d), "o", color=f"C{k}", ms=8,
             label=f"nominal {ax}: Re = {float(d.external_resistance):.3g} ohm, c = {coefficient(d):.0f} N s/m")
ax1.set_xlabel("external resistance Re (ohm)"); ax1.set_ylabel("low-speed damping coefficient c (N s/m)")
ax1.legend(fontsize=8)
ax2.semilogx(re, [load_fraction(ehsa.damper_front, r) for r in re])
ax2.set_xlabel("external resistance Re (ohm)"); ax2.set_ylabel("load fraction eta Re / (Ri + Re) (-)")
ax2.set_ylim(0, 1); ax2.axhline(float(ehsa.damper_front.efficiency), color="k", ls="--", lw=0.8, label="eta")
ax2.legend(fontsize=8)
plt.tight_layout(); plt.show()
v = np.array([0.05, 0.1, 0.3])   # m/s
for ax, d in dampers.items():
    x = float(d.pole_pairs) * float(d.transmission_ratio) * v * float(d.inductance) / float(d.resistance)
    print(f"{ax}: inductive roll-off 1 / (1 + (p Omega L / R)^2) at v = {v.tolist()} m/s: {np.round(1 / (1 + x**2), 3).tolist()}")"""),
        ("md", """## 2 The resistance scan and the optimum resistance

`ej.optimise_ehsa` first scans Re (the same value front and rear; the car handed to it has equal
nominal resistances so that its optimiser, which moves the two together, keeps them equal too,
see the note in the code) over 0.05-20 ohm on a fixed set
of road seeds, then maximises the total electrical power of the four dampers by a log-barrier BFGS
on the seed-averaged (sample-average) problem, with exact AD gradients through the simulator, from
the best feasible scan point. The constraints: a_wz at the CoG <= 1.6 m/s^2 (the report's comfort
limit) and xi_rms <= 0.25 at each axle. The default xi_rms limit, 1/3 (a Gaussian xi then reaches
lift-off, xi = 1, three standard deviations out), does not bind anywhere below 20 ohm at this speed
and roughness: the optimum would then sit on the upper bound of Re. With 0.25 it binds inside the
range. a_wz is also shown above each axle (where the report quoted it in section 7.2), but only
the CoG value is constrained (`awz_points=("CoG",)`, the default, as in the cut-off study)."""),
        ("code", """# one common external resistance for the four dampers (per_axle=True designs front and rear apart)
t0 = time.perf_counter()
des = ej.optimise_ehsa(ehsa, speed, gd, **design_kw)
print(f"optimise_ehsa (external resistance): {time.perf_counter() - t0:.0f} s, {N_SEEDS} seeds x {DURATION:.0f} s, feasible: {des.feasible}")
print(f"scan start {des.start['external_resistance_ohm']:.3g} ohm ({des.start['power_electrical_W']:.2f} W)")
for it in des.iterations:
    print(f"  barrier {it['barrier']:.0e}: {it['steps']:3d} BFGS steps, converged {it['converged']}, Re = {it['design']['external_resistance']:.4g} ohm")
re_opt = des.optimum["external_resistance_ohm"]
print(f"optimum Re = {re_opt:.3f} ohm: electrical power {des.power_electrical_W['mean']:.2f} ± {des.power_electrical_W['sem']:.2f} W, "
      f"mechanical {des.power_mechanical_W['mean']:.2f} ± {des.power_mechanical_W['sem']:.2f} W (four dampers)")
print(f"damping coefficient there: front {coefficient(ehsa.damper_front, re_opt):.0f}, rear {coefficient(ehsa.damper_rear, re_opt):.0f} N s/m")
for k, c in des.constraints.items():
    print(f"  {k:15s} {c['value']:.4f} ± {c['sem']:.4f}  (limit {c['limit']:.3g}, {c['value'] / c['limit']:.1%} of it)")

sc = {k: np.asarray(v) for k, v in des.scan.items()}
r_s = sc["external_resistance_ohm"]
law = 2 * np.pi**2 * ej.N0**2 * gd * speed * (float(ehsa.tyre_rate_front) + float(ehsa.tyre_rate_rear))   # W, four corners
fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
ax[0].semilogx(r_s, sc["power_mechanical_W"], "o-", label="mechanical, sum of E[F v]")
ax[0].semilogx(r_s, sc["power_electrical_W"], "s-", label="electrical, to the loads")
ax[0].axhline(law, color="k", ls="--", lw=0.8, label=f"quarter-car law, 4 corners ({law:.0f} W)")
ax[0].plot(re_opt, des.power_electrical_W["mean"], "r*", ms=14, label=f"optimum {re_opt:.2f} ohm")
ax[0].set_ylabel("total power of the four dampers (W)"); ax[0].set_ylim(0, None)
for k, lab in (("CoG", "CoG (constrained)"), ("front", "above the front axle"), ("rear", "above the rear axle")):
    ax[1].semilogx(r_s, sc[f"awz_m_s2[{k}]"], "o-", label=lab)
ax[1].axhline(AWZ_LIMIT, color="k", ls="--", lw=0.8, label=f"limit {AWZ_LIMIT} m/s$^2$")
ax[1].set_ylabel("a_wz, ISO 2631 weighted RMS (m/s$^2$)")
for k in ("front", "rear"):
    ax[2].semilogx(r_s, sc[f"xi_rms[{k}]"], "o-", label=k)
ax[2].axhline(XI_RMS_MAX, color="k", ls="--", lw=0.8, label=f"limit {XI_RMS_MAX}")
ax[2].set_ylabel("RMS road-holding index xi_rms (-)")
for a in ax:
    a.axvline(re_opt, color="r", lw=0.8, alpha=0.6)
    a.set_xlabel("external resistance Re (ohm), front = rear"); a.legend(fontsize=8); a.grid(True, which="both", alpha=0.25)
fig.suptitle(f"Sunswift VII with generator dampers, {speed * 3.6:.0f} km/h, Gd = {gd:.3g} m$^3$, {N_SEEDS} seeds x {DURATION:.0f} s")
plt.tight_layout(); plt.show()
print(f"quarter-car law, four corners: {law:.2f} W")
print(" Re (ohm)  c (N s/m)  P_el (W)  P_mech (W)  P_el/P_mech  eta Re/(Ri+Re)  xi_rms F / R    a_wz CoG / F / R (m/s^2)")
for i, r in enumerate(r_s):
    print(f"{r:9.3f}  {coefficient(ehsa.damper_front, r):9.0f}  {sc['power_electrical_W'][i]:8.2f}  {sc['power_mechanical_W'][i]:10.2f}"
          f"  {sc['power_electrical_W'][i] / sc['power_mechanical_W'][i]:11.3f}  {load_fraction(ehsa.damper_front, r):14.3f}"
          f"  {sc['xi_rms[front]'][i]:.3f} / {sc['xi_rms[rear]'][i]:.3f}  {sc['awz_m_s2[CoG]'][i]:.3f} / {sc['awz_m_s2[front]'][i]:.3f} / {sc['awz_m_s2[rear]'][i]:.3f}")"""),
        ("md", """## 3 The transmission ratio too

With the transmission ratio r free as well (the same front and rear; the default range 157-628
rad/m, ball-screw leads 40-10 mm: a finer lead with the smallest resistance would be too stiff for
RK4 at dt = 1 ms, which `optimise_ehsa` checks up front), the damping c = r^2 Kt Ke / (R eta) and the load fraction eta Re / (Ri + Re) are
no longer tied together: a larger Re raises the load fraction while a larger r restores the damping.
The scan shown by this result is at the optimum's ratio."""),
        ("code", """t0 = time.perf_counter()
des2 = ej.optimise_ehsa(ehsa, speed, gd, variables=("external_resistance", "transmission_ratio"), **design_kw)
print(f"optimise_ehsa (resistance and ratio): {time.perf_counter() - t0:.0f} s, feasible: {des2.feasible}")
for it in des2.iterations:
    d = it["design"]
    print(f"  barrier {it['barrier']:.0e}: {it['steps']:3d} BFGS steps, converged {it['converged']}, "
          f"Re = {d['external_resistance']:.4g} ohm, r = {d['transmission_ratio']:.4g} rad/m")
re2, r2 = des2.optimum["external_resistance_ohm"], des2.optimum["transmission_ratio_rad_m"]
print(f"optimum Re = {re2:.3f} ohm, r = {r2:.1f} rad/m (lead {2e3 * np.pi / r2:.2f} mm): "
      f"electrical power {des2.power_electrical_W['mean']:.2f} ± {des2.power_electrical_W['sem']:.2f} W "
      f"({des2.power_electrical_W['mean'] / des.power_electrical_W['mean'] - 1:+.2%} on the resistance-only optimum)")
print(f"damping coefficient: front {coefficient(ehsa.damper_front, re2, r2):.0f}, rear {coefficient(ehsa.damper_rear, re2, r2):.0f} N s/m; "
      f"load fraction {load_fraction(ehsa.damper_front, re2):.3f} (resistance only: {load_fraction(ehsa.damper_front, re_opt):.3f})")

lines = ["| constraint | limit | Re only: value ± sem | % of limit | Re and r: value ± sem | % of limit |", "|---|---:|---:|---:|---:|---:|"]
for k, c in des.constraints.items():
    c2 = des2.constraints[k]
    lines.append(f"| {k} | {c['limit']:.3g} | {c['value']:.4f} ± {c['sem']:.4f} | {c['value'] / c['limit']:.1%} | "
                 f"{c2['value']:.4f} ± {c2['sem']:.4f} | {c2['value'] / c2['limit']:.1%} |")
lines.append(f"| electrical power (W) | - | {des.power_electrical_W['mean']:.2f} ± {des.power_electrical_W['sem']:.2f} | - | "
             f"{des2.power_electrical_W['mean']:.2f} ± {des2.power_electrical_W['sem']:.2f} | - |")
lines.append(f"| mechanical power (W) | - | {des.power_mechanical_W['mean']:.2f} ± {des.power_mechanical_W['sem']:.2f} | - | "
             f"{des2.power_mechanical_W['mean']:.2f} ± {des2.power_mechanical_W['sem']:.2f} | - |")
display(Markdown("\\n".join(lines)))
for label, d in (("resistance only", des), ("resistance and ratio", des2)):
    binding = [k for k, c in d.constraints.items() if c["value"] > 0.98 * c["limit"]]
    top = {"external": d.inputs["resistance_range_ohm"][1], "transmission": d.inputs["ratio_range_rad_m"][1]}
    bounds = [k for k, v in d.optimum.items() if v > 0.99 * top[k.split("_")[0]]]
    print(f"{label}: binding constraints (within 2 % of the limit): {binding or 'none'}; design variables at their upper bound: {bounds or 'none'}")

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4))
for d, ls, lab in ((des, "o-", f"r = {float(ehsa.damper_front.transmission_ratio):.0f} rad/m (nominal)"), (des2, "s--", f"r = {r2:.0f} rad/m (optimum)")):
    s_ = {k: np.asarray(v) for k, v in d.scan.items()}
    ax1.semilogx(s_["external_resistance_ohm"], s_["power_electrical_W"], ls, label=lab)
    ax2.semilogx(s_["external_resistance_ohm"], s_["xi_rms[front]"], ls, label="front, " + lab)
ax1.plot([re_opt, re2], [des.power_electrical_W["mean"], des2.power_electrical_W["mean"]], "r*", ms=12, label="optima")
ax2.axhline(XI_RMS_MAX, color="k", ls="--", lw=0.8, label=f"limit {XI_RMS_MAX}")
ax1.set_ylabel("total electrical power (W)"); ax2.set_ylabel("xi_rms front (-)")
for a in (ax1, ax2):
    a.set_xlabel("external resistance Re (ohm)"); a.legend(fontsize=8); a.grid(True, which="both", alpha=0.25)
plt.tight_layout(); plt.show()"""),
        ("md", """## 4 The physics

(Numbers from the full run of this notebook: 4 seeds x 10 s, the same seeds for every evaluation.)

* **The mechanical power hardly depends on the damping.** For a quarter car on a road with an
  ISO 8608 spectrum, the mean power dissipated in the damper equals the power the tyre puts in,
  pi^2 n0^2 Gd u k_t, whatever the damping, the spring and the masses (the quarter-car law; the
  report's eq. (22), Zuo & Zhang). The full car follows it closely: while Re goes from 0.05 to
  20 ohm and the damping coefficient falls 58-fold (12 500 to 216 N s/m), the mechanical power of the
  four dampers falls only from 108 to 101 W, against 109 W by the law (the default road cut-off at
  0.01 cycles/m removes a little of the longest waves). It rises slightly with damping.
* **So the electrical power is the load fraction.** The electrical power is
  eta Re / (Ri + Re) times the mechanical one (the P_el/P_mech column equals it): it rises steeply
  while Re is comparable with Ri = 0.3 ohm and saturates towards eta = 0.9 of the mechanical power.
  For the power alone, more Re is always better.
* **But a larger Re means less damping.** c = r^2 Kt Ke / ((Ri + Re) eta) falls like 1/(Ri + Re):
  at large Re the wheel-hop and body modes are less damped, and the tyre-force fluctuation (xi) and
  the body acceleration (a_wz) grow. Very small Re is bad too (below 0.3 ohm, c above 7000 N s/m,
  the front xi_rms passes 0.25): the damper locks the wheel to the body, and the body takes the
  road's short waves, so xi and a_wz have a
  minimum in between (xi near 1-3 ohm, a_wz at the CoG near 6 ohm).
* **Which constraint binds.** With equal front and rear resistances the rear road-holding index
  binds first: xi_rms rear reaches 0.25 at Re = 10.2 ohm (c = 416 N s/m at both axles, against the
  report's 4550 / 6960 N s/m), where the optimum sits, with 89.2 ± 3.1 W delivered (102 W
  mechanical, load fraction 0.874). The front xi_rms is then 0.23 (it would reach 0.25 only near
  12.5 ohm), and the constrained CoG a_wz, 0.42 m/s^2, is a quarter of its 1.6 m/s^2 limit. Above
  the axles a_wz is much larger (pitch and roll add to the heave there): it passes 1.6 m/s^2 near
  9.5 ohm (rear) and 10.5 ohm (front), so `awz_points=("CoG", "front", "rear")` would bind at about
  the same resistance. Beyond the
  limit little is to be had: 20 ohm would give 89.9 W.
* **The transmission ratio.** With r free the damping and the load fraction are decoupled
  (c depends on r^2 / (Ri + Re)): a larger Re raises the load fraction and a larger r restores
  the damping, so the optimiser moves towards the largest Re and ratio the box and the xi
  constraint allow (printed above); what is left to gain is small, because the load fraction at
  the resistance-only optimum is already close to its ceiling eta = 0.9. The rotor speed r v and
  the inductive roll-off (p r v L / R) set the practical limits of a finer lead.
* **Monte-Carlo caveat.** The optimum is that of the sample-average problem on these road seeds
  (common random numbers make it smooth and deterministic); the constraint values carry the
  standard errors shown, so a limit met at the optimum is met on these seeds, not with certainty
  on every road (more seeds and longer runs move the binding resistance by about its sem)."""),
        ("code", """print(f"notebook run time {time.perf_counter() - T_START:.0f} s ({'quick' if QUICK else 'full'} mode)")"""),
    ],
}


def build(execute: bool = False, only=None):
    """Write (and with ``execute`` run) the notebooks; ``only``: names or prefixes to build."""
    names = list(NOTEBOOKS)
    if only:
        unknown = [o for o in only if not any(n.startswith(o) for n in names)]
        if unknown:
            raise SystemExit(f"no notebook named {', '.join(unknown)}; have {', '.join(names)}")
        names = [n for n in names if any(n.startswith(o) for o in only)]
    for name in names:
        cells = NOTEBOOKS[name]
        nb = nbf.v4.new_notebook()
        nb.cells = [nbf.v4.new_markdown_cell(src) if kind == "md" else nbf.v4.new_code_cell(src) for kind, src in cells]
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
        path = HERE / name
        if execute:
            from nbclient import NotebookClient

            NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
        nbf.write(nb, path)
        print("wrote", path)


if __name__ == "__main__":
    build(execute="--execute" in sys.argv, only=[a for a in sys.argv[1:] if not a.startswith("--")])
