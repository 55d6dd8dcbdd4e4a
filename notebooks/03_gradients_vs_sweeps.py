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
# # 03 Sensitivities by jax.grad against the report's one-at-a-time sweeps (section 7.2, Figs. 23-27)
#
# **Purpose.** The report's section 7.2 studied the sensitivity of the harvestable power, the
# road-holding index xi and the weighted body acceleration a_wz by changing one parameter at a time
# (Figs. 23-27, one road seed each). Here (1) one reverse-mode AD pass through the Monte-Carlo
# simulator (`ej.sensitivity`) gives the elasticities E = d ln(metric) / d ln(parameter) of every
# metric with respect to every parameter at once, with standard errors over road seeds; (2) the
# report's five sweeps (`REPORT_SWEEPS`, `ej.one_at_a_time`) are redone on common road seeds with the
# AD tangent lines 1 + E (f - 1) drawn on them; (3) the ratios the report quotes (`REPORT_QUOTES`)
# are set beside ours and the differences discussed; (4) for the linear-damper car the Monte-Carlo AD
# elasticities are checked against the exact frequency-domain gradients (`jax.grad` of
# `ej.spectral_metrics`); (5) the cost of a sensitivity call against a plain simulation.
# Sunswift VII, Table 6 dampers, 60 km/h, ISO 8608 class B (Gd(n0) = 64e-6 m^3). Units are SI;
# elasticities and ratios are dimensionless.

# %%
import os
import time

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

import ehsa_jax as ej
from ehsa_jax.report import REPORT_QUOTES, REPORT_SWEEPS

QUICK = bool(os.environ.get("EHSA_QUICK"))  # the test suite runs the notebooks small

if QUICK:  # the test suite's small runs: compile fast (XLA optimisations off), the runs are short anyway
    jax.config.update("jax_disable_most_optimizations", True)
T_START = time.perf_counter()
N_SEEDS = 2 if QUICK else 16            # road seeds, shared by every run (common random numbers)
DURATION = 0.5 if QUICK else 10.0       # measured s per run (after 2 s of warm-up)
METRICS = ("power_mean_W", "power_rms_W", "xi_rms", "awz_m_s2")
speed, gd = ej.kmh(60), ej.iso_class_gd("B")   # 60 km/h; Gd(n0) = 64e-6 m^3
run_kw = dict(metrics=METRICS, seeds=N_SEEDS, duration=DURATION, warmup=0.5 if QUICK else 2.0)
car = ej.sunswift_vii("table")
lin = ej.sunswift_vii("linear")

# %% [markdown]
# ## 1 Every elasticity from one AD pass
#
# `ej.sensitivity` differentiates each road seed's metrics with respect to the log of every parameter
# (the vehicle's physical leaves, the whole force scale of each damper table, and the road's speed and
# roughness): E = mean_s(dm_s / d ln p) / mean_s(m_s), with a delta-method standard error over seeds.
# Reverse mode costs one backward pass per output (here 9: mean and RMS power, xi at each axle,
# a_wz at the CoG and above each axle), whatever the number of parameters (19).

# %%
sens = ej.sensitivity(car, speed, gd, **run_kw)
print(f"{N_SEEDS} seeds x {DURATION:g} s, {sens.mode} mode, {sens.seconds:.1f} s including compilation, "
      f"{int(sens.failed.sum())} failed seeds")
print(sens.table())

# %%
E, S = sens.elasticity, sens.elasticity_sem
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
fig.suptitle(f"Table 6 dampers, {speed * 3.6:.0f} km/h, Gd = {gd:.3g} m$^3$, {N_SEEDS} seeds x {DURATION:g} s (error bars ± 2 sem)")
plt.tight_layout(); plt.show()
for pt in ("front", "rear"):
    e, se = sens.of("power_mean_W", pt, f"tyre_rate_{pt}")
    print(f"d ln P[{pt}] / d ln k_t,{pt} = {e:.3f} ± {se:.3f} (quarter-car law: 1); "
          f"d ln P[{pt}] / d ln Gd = {sens.of('power_mean_W', pt, 'gd')[0]:.3f} (law: 1)")

# %% [markdown]
# ## 2 The report's sweeps with the AD tangents
#
# `ej.one_at_a_time` scales one parameter by each factor of the report's sweep, every factor and seed
# in one vectorised simulation on the same road seeds, and returns the ratio of each seed-averaged
# metric to its value at factor 1 with a paired standard error. The dashed lines are the tangents
# 1 + E (f - 1) from the elasticities of section 1 (the same seeds and run length; Fig. 27, a sweep
# of the linear front damper, uses the linear-damper car, whose sensitivity is computed here too).
# Power is the mean of F v (solid) and the RMS of the instantaneous power F v (dotted, no tangent);
# a_wz is taken above each axle, as in the report's figures. Quick mode sweeps three factors.

# %%
sens_lin = ej.sensitivity(lin, speed, gd, **run_kw)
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
plt.tight_layout(); plt.show()

# %% [markdown]
# ## 3 The report's quoted ratios beside ours
#
# Our ratio (mean over seeds, ± paired standard error), the AD tangent's prediction 1 + E (f - 1) and
# the power-law extrapolation f^E (the tangent in log-log axes, better for large steps of a metric
# that scales like a power of the parameter, e.g. ~1/mass), and the report's number (one seed, an
# unstated run length, its Simulink model). The last column gives, for power, the ratio of the RMS
# of the instantaneous power (the report's "RMS harvestable power" may be either) and, for a_wz,
# the ratio at the CoG instead of above the axle (the report does not say where its a_wz was taken).

# %%
lines = [("| Fig. | parameter | factor f | metric [point] | report | ours ± sem | tangent 1 + E (f - 1) | power law f^E | "
          "ours, RMS power / a_wz at the CoG |"), "|---|---|---:|---|---:|---:|---:|---:|---:|"]
rows = []
for fig, f, metric, point, r in REPORT_QUOTES:
    res = sweeps[fig]
    if not np.any(np.isclose(res.factors, f)):
        continue
    ours, sem = res.at(f, metric, point)
    e = slopes[fig][(metric, point)][0]
    other = {"power_mean_W": ("power_rms_W", point), "awz_m_s2": ("awz_m_s2", "CoG")}.get(metric)
    alt = f"{res.at(f, *other)[0]:.3f}" if other else "-"
    rows.append((fig, f, metric, point, r, ours, sem, 1 + e * (f - 1)))
    lines.append(f"| {fig[3:]} | {REPORT_SWEEPS[fig]['parameter']} | {f:g} | {metric} [{point}] | {r:.3f} | "
                 f"{ours:.3f} ± {sem:.3f} | {1 + e * (f - 1):.3f} | {f**e:.3f} | {alt} |")
display(Markdown("\n".join(lines)))
for fig, f, metric, point, r, ours, sem, tan in rows:
    print(f"{fig} x{f:<4g} {metric:13s} {point:5s}: report change {r - 1:+7.1%}, ours {ours - 1:+7.1%} ± {sem:.1%}")
f27 = sweeps["fig27"].factors.max()
print(f"fig27, front damping x{f27:g}: rear mean power {sweeps['fig27'].at(f27, 'power_mean_W', 'rear')[0] - 1:+.1%}, "
      f"front {sweeps['fig27'].at(f27, 'power_mean_W', 'front')[0] - 1:+.1%} (E rear = {slopes['fig27'][('power_mean_W', 'rear')][0]:+.3f})")
e, _ = sens.of("power_mean_W", "front", "tyre_rate_front")
print(f"the report's +32 % at 1.4 x k_t is an elasticity ln 1.32 / ln 1.4 = {np.log(1.32) / np.log(1.4):.3f}; ours {e:.3f}")


# %% [markdown]
# **Why they differ.** (Numbers from the full run of this notebook: 16 seeds x 10 s.)
#
# * **Tyre rate (Fig. 23).** Our front mean power has elasticity 0.96 ± 0.01 with respect to the
#   front tyre rate (0.99 exactly for the linear-damper car, section 4), close to the quarter-car law
#   P = pi^2 n0^2 Gd u k_t (elasticity 1): a 1.4x tyre rate gives +38 % power where the report
#   found +32 %, which is an elasticity of 0.83. P is nearly linear in k_t, so the tangent holds over
#   the whole sweep. xi_rms and a_wz rise with the tyre rate as in the report, a little more (+20 %
#   against +16 %, +7 % against +5 %), and the rear axle hardly feels the front tyre (as reported).
# * **Rear tyre (Fig. 24).** A rear tyre at 0.4x changes the front power and xi by less than 1 %
#   here (E of the front power with respect to the rear tyre rate is -0.03); the report quoted -4 %
#   and -3 %. The coupling through the body that the report invokes exists but is weak.
# * **Body mass (Fig. 25).** xi and a_wz at the CoG scale almost like 1/mass (elasticities -0.95 and
#   -1.09): for the empty car (0.67x) we find +46 % xi and +50 % a_wz at the CoG, the report's +45 %
#   and +49 %. Above the front axle, where `REPORT_QUOTES` takes a_wz, it changes by only +5 %,
#   because there the body's pitch and roll dominate a_wz and the sweep keeps their inertias
#   nominal: the report's a_wz is most likely the heave (CoG) value. For such a power law the
#   tangent 1 + E (f - 1) is poor at f = 0.67 (1.31 for xi) and f^E is close (1.46).
# * **Front unsprung mass (Fig. 26).** Doubling it lowers our front power by 1 % (the law: 0); the
#   report found +4.2 %. xi_rms rises +2.8 % where the report quoted +0.1 %, a_wz above the axle
#   +2.6 % against +5.3 %. These are few-per-cent effects, the size of the differences between
#   one seed's and another's sweep, and of the model differences below.
# * **Damping (Fig. 27, linear dampers).** The front power is nearly independent of the front
#   damping (-2.7 % at 1.4x; report -2 %), as the quarter-car law says, while the rear power rises
#   with it (energy passes to the rear through the body), as the report noted, though modestly here.
# * **One seed, and the model.** Each of the report's curves is one road seed: the common seed makes
#   a curve smooth, but its level and slope carry that seed's scatter, a few per cent in a short run.
#   Our paired standard errors are those of 16 seeds. A difference of a few per cent on a 1-5 %
#   effect is within what one seed can do; +32 % against +38 % in the tyre sweep is more than that and
#   points to the model. The report's eq. (13) road (2x the ISO 8608 PSD) and an RMS rather than a
#   mean power (the last column: +40 %) scale the metrics but hardly their ratios, so they do not
#   explain it; its band-limited Simulink noise, which cuts the short waves that load the tyre, may.

# %% [markdown]
# ## 4 Monte-Carlo AD against the exact gradients (linear dampers)
#
# With linear dampers the car is a linear system, and `ej.spectral_metrics` gives its exact
# stationary metrics as a differentiable JAX function: forward-mode AD of its log outputs (reduced to the
# same axle points) gives the exact elasticities (`jax.jacfwd`: every output's gradient, each row
# what `jax.grad` of that output gives), to set beside the Monte-Carlo AD estimates of
# section 2's `sens_lin`. The two should agree within a few standard errors (the Monte-Carlo ones
# come from a finite number of finite-length runs; the rms of a Gaussian power is sqrt(3) x its
# mean, so the RMS-power row of the spectral engine is exact too).

# %%
def axle(x, metric, point):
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
display(Markdown("\n".join(lines)))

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
print(f"d ln P[front] / d ln k_t,front: MC {E_mc[o, j]:.4f} ± {S_mc[o, j]:.4f}, exact {E_exact[o, j]:.4f} (quarter-car law 1)")

# %% [markdown]
# ## 5 What a sensitivity costs
#
# One `ej.sensitivity` call (all parameters x all outputs, per seed) against one `ej.simulate` of the
# same seeds and run length, both after compilation (the second call of each). Central finite
# differences would need 2 simulations per parameter (38 here), and would not be per seed.

# %%
t0 = time.perf_counter()
again = ej.sensitivity(car, speed, gd, **run_kw)
t_sens = time.perf_counter() - t0
sim_kw = dict({k: v for k, v in run_kw.items() if k != "metrics"}, control_variate=False)  # the plain run
ej.simulate(car, speed, gd, **sim_kw)                 # compiles
t0 = time.perf_counter()
sim = ej.simulate(car, speed, gd, **sim_kw)
t_sim = time.perf_counter() - t0
n_p, n_o = len(sens.parameters), len(sens.outputs)
print(f"one sensitivity ({sens.mode} mode, {n_p} parameters x {n_o} outputs per seed, {N_SEEDS} seeds x {DURATION:g} s): {t_sens:.2f} s "
      f"(first call, with compilation: {sens.seconds:.1f} s)")
print(f"one simulate of the same seeds: {t_sim:.3f} s -> a sensitivity costs {t_sens / t_sim:.0f} simulations, "
      f"{t_sens / t_sim / n_o:.1f} per output; central differences would cost {2 * n_p} simulations")
print(f"second call reproduces the first: largest elasticity difference {np.max(np.abs(again.elasticity - sens.elasticity)):.1e}")
print(f"the same values: mean front power {sim.mean('power_mean_W')[:2].mean():.4f} W (simulate) vs "
      f"{sens.mean[sens.index('power_mean_W', 'front')]:.4f} W (sensitivity)")

# %% [markdown]
# On a small run like this one (2 shared CPU cores), one reverse-mode sensitivity costs the number of
# plain simulations printed above: 8 to 70 in our builds (a ratio of two sub-second timings on shared
# cores), so about as much as central differences of all 19 parameters, or less. What it buys: exact derivatives of the sample-average metrics (no step size to choose, no
# truncation error, no trouble at the kink where the rear road delay crosses a whole number of time
# steps as the speed changes), per seed (so standard errors of the elasticities come free), and a cost
# set by the number of outputs rather than of parameters (a vehicle with more parameters, or per-corner
# parameters, costs the same). For a few parameters `mode="forward"` costs one tangent each, and for
# linear dampers the spectral engine gives the exact stationary gradients in some 60 ms once compiled
# (`benchmarks/RESULTS.md`).

# %%
print(f"notebook run time {time.perf_counter() - T_START:.0f} s ({'quick' if QUICK else 'full'} mode)")
