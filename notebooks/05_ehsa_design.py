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
# # 05 EHSA design: the generator's load resistance and transmission ratio
#
# **Purpose.** Choose the external load resistance Re of the energy-harvesting shock absorbers
# (EHSA: a rotary permanent-magnet generator behind a ball screw, `damper="ehsa"`), and then its
# transmission ratio too, to maximise the electrical power delivered to the loads of the Sunswift VII
# at 60 km/h on an ISO 8608 class-B road, subject to a ride-comfort limit (ISO 2631 weighted RMS
# vertical acceleration a_wz at the CoG) and a road-holding limit (RMS road-holding index xi_rms at
# each axle). (1) The generator damper and its low-speed damping coefficient; (2) the resistance
# scan and the optimum from `ej.optimise_ehsa` (a log-barrier BFGS on AD gradients through the
# simulator); (3) the same with the transmission ratio free; (4) the physics of why the optimum is
# where it is. Units are SI (ohm, rad/m, N s/m, W, m/s^2; xi is dimensionless).

# %%
import os
import time

import jax
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

import ehsa_jax as ej

QUICK = bool(os.environ.get("EHSA_QUICK"))  # the test suite runs the notebooks small

if QUICK:  # the test suite's small runs: compile fast (XLA optimisations off), the runs are short anyway
    jax.config.update("jax_disable_most_optimizations", True)
T_START = time.perf_counter()
N_SEEDS = 2 if QUICK else 4             # road seeds shared by every evaluation (common random numbers)
DURATION = 1.0 if QUICK else 10.0       # measured s per run (after 2 s of warm-up)
N_SCAN = 4 if QUICK else 16             # external resistances scanned, 0.05-20 ohm (log spaced)
BARRIER = (1e-2,) if QUICK else (1e-2, 1e-3, 1e-4)   # log-barrier weights, decreasing
MAX_STEPS = 4 if QUICK else 60          # BFGS steps per barrier weight
AWZ_LIMIT = ej.COMFORT_LIMIT_M_S2       # 1.6 m/s^2, the report's comfort limit (a_wz at the CoG)
XI_RMS_MAX = 0.25                       # RMS road-holding index at each axle (the default 1/3 would not bind below 20 ohm)
speed, gd = ej.kmh(60), ej.iso_class_gd("B")   # 60 km/h; Gd(n0) = 64e-6 m^3
ehsa = ej.sunswift_vii("ehsa")
design_kw = dict(seeds=N_SEEDS, duration=DURATION, n_scan=N_SCAN, barrier=BARRIER, max_steps=MAX_STEPS,
                 awz_limit=AWZ_LIMIT, xi_rms_max=XI_RMS_MAX)

# %% [markdown]
# ## 1 The generator damper
#
# The damper velocity v turns the rotor at Omega = r v (r: transmission ratio, rad/m; a ball screw
# of lead l has r = 2 pi / l). The generator torque is T = Kt Ke Omega / (R (1 + (p Omega L / R)^2))
# (the report's eq. (1); R = Ri + Re the circuit resistance, L its inductance, p the pole pairs) and
# the transmission has efficiency eta, so the damper force is F = r T / eta. At low speed this is
# viscous, F = c v with
#
#     c = r^2 Kt Ke / (R eta),
#
# and of the mechanical power F v the load Re receives the fraction eta Re / (Ri + Re) (the rest
# heats the winding and the transmission). The package's Sunswift generator damper has Re chosen so
# that c equals the report's linear dampers (4550 / 6960 N s/m).

# %%
rows = ["| quantity | symbol | front | rear | unit |", "|---|:---:|---:|---:|:---|"]
fields = [("torque constant", "Kt", "torque_constant", "N m/A"), ("EMF constant", "Ke", "emf_constant", "V s/rad"),
          ("internal resistance", "Ri", "internal_resistance", "ohm"), ("external resistance", "Re", "external_resistance", "ohm"),
          ("inductance", "L", "inductance", "H"), ("pole pairs", "p", "pole_pairs", "-"),
          ("transmission ratio", "r", "transmission_ratio", "rad/m"), ("transmission efficiency", "eta", "efficiency", "-")]
dampers = {"front": ehsa.damper_front, "rear": ehsa.damper_rear}
for name, sym, attr, unit in fields:
    rows.append(f"| {name} | {sym} | " + " | ".join(f"{float(getattr(d, attr)):.4g}" for d in dampers.values()) + f" | {unit} |")
def coefficient(d, re=None, ratio=None):
    """Low-speed damping coefficient r^2 Kt Ke / ((Ri + Re) eta), N s/m at the damper."""
    re = float(d.external_resistance) if re is None else re
    ratio = float(d.transmission_ratio) if ratio is None else ratio
    return ratio**2 * float(d.torque_constant) * float(d.emf_constant) / ((float(d.internal_resistance) + re) * float(d.efficiency))
def load_fraction(d, re):
    return float(d.efficiency) * re / (float(d.internal_resistance) + re)
rows.append("| ball-screw lead 2 pi / r | l | " + " | ".join(f"{2e3 * np.pi / float(d.transmission_ratio):.4g}" for d in dampers.values()) + " | mm |")
rows.append("| low-speed coefficient r^2 Kt Ke / (R eta) | c | " + " | ".join(f"{coefficient(d):.0f}" for d in dampers.values()) + " | N s/m |")
rows.append("| load fraction eta Re / (Ri + Re) | - | " + " | ".join(f"{float(d.load_fraction()):.3f}" for d in dampers.values()) + " | - |")
display(Markdown("\n".join(rows)))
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
    print(f"{ax}: inductive roll-off 1 / (1 + (p Omega L / R)^2) at v = {v.tolist()} m/s: {np.round(1 / (1 + x**2), 3).tolist()}")

# %% [markdown]
# ## 2 The resistance scan and the optimum resistance
#
# `ej.optimise_ehsa` first scans Re (the same value front and rear; the car handed to it has equal
# nominal resistances so that its optimiser, which moves the two together, keeps them equal too,
# see the note in the code) over 0.05-20 ohm on a fixed set
# of road seeds, then maximises the total electrical power of the four dampers by a log-barrier BFGS
# on the seed-averaged (sample-average) problem, with exact AD gradients through the simulator, from
# the best feasible scan point. The constraints: a_wz at the CoG <= 1.6 m/s^2 (the report's comfort
# limit) and xi_rms <= 0.25 at each axle. The default xi_rms limit, 1/3 (a Gaussian xi then reaches
# lift-off, xi = 1, three standard deviations out), does not bind anywhere below 20 ohm at this speed
# and roughness: the optimum would then sit on the upper bound of Re. With 0.25 it binds inside the
# range. a_wz is also shown above each axle (where the report quoted it in section 7.2), but only
# the CoG value is constrained (`awz_points=("CoG",)`, the default, as in the cut-off study).

# %%
# one common external resistance for the four dampers (per_axle=True designs front and rear apart)
t0 = time.perf_counter()
des = ej.optimise_ehsa(ehsa, speed, gd, **design_kw)
print(f"optimise_ehsa (external resistance): {time.perf_counter() - t0:.0f} s, {N_SEEDS} seeds x {DURATION:g} s, feasible: {des.feasible}")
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
fig.suptitle(f"Sunswift VII with generator dampers, {speed * 3.6:.0f} km/h, Gd = {gd:.3g} m$^3$, {N_SEEDS} seeds x {DURATION:g} s")
plt.tight_layout(); plt.show()
print(f"quarter-car law, four corners: {law:.2f} W")
print(" Re (ohm)  c (N s/m)  P_el (W)  P_mech (W)  P_el/P_mech  eta Re/(Ri+Re)  xi_rms F / R    a_wz CoG / F / R (m/s^2)")
for i, r in enumerate(r_s):
    print(f"{r:9.3f}  {coefficient(ehsa.damper_front, r):9.0f}  {sc['power_electrical_W'][i]:8.2f}  {sc['power_mechanical_W'][i]:10.2f}"
          f"  {sc['power_electrical_W'][i] / sc['power_mechanical_W'][i]:11.3f}  {load_fraction(ehsa.damper_front, r):14.3f}"
          f"  {sc['xi_rms[front]'][i]:.3f} / {sc['xi_rms[rear]'][i]:.3f}  {sc['awz_m_s2[CoG]'][i]:.3f} / {sc['awz_m_s2[front]'][i]:.3f} / {sc['awz_m_s2[rear]'][i]:.3f}")

# %% [markdown]
# ## 3 The transmission ratio too
#
# With the transmission ratio r free as well (the same front and rear; the default range 157-628
# rad/m, ball-screw leads 40-10 mm: a finer lead with the smallest resistance would be too stiff for
# RK4 at dt = 1 ms, which `optimise_ehsa` checks up front), the damping c = r^2 Kt Ke / (R eta) and the load fraction eta Re / (Ri + Re) are
# no longer tied together: a larger Re raises the load fraction while a larger r restores the damping.
# The scan shown by this result is at the optimum's ratio.

# %%
t0 = time.perf_counter()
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
display(Markdown("\n".join(lines)))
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
plt.tight_layout(); plt.show()

# %% [markdown]
# ## 4 The physics
#
# (Numbers from the full run of this notebook: 4 seeds x 10 s, the same seeds for every evaluation.)
#
# * **The mechanical power hardly depends on the damping.** For a quarter car on a road with an
#   ISO 8608 spectrum, the mean power dissipated in the damper equals the power the tyre puts in,
#   pi^2 n0^2 Gd u k_t, whatever the damping, the spring and the masses (the quarter-car law; the
#   report's eq. (22), Zuo & Zhang). The full car follows it closely: while Re goes from 0.05 to
#   20 ohm and the damping coefficient falls 58-fold (12 500 to 216 N s/m), the mechanical power of the
#   four dampers falls only from 108 to 101 W, against 109 W by the law (the default road cut-off at
#   0.01 cycles/m removes a little of the longest waves). It rises slightly with damping.
# * **So the electrical power is the load fraction.** The electrical power is
#   eta Re / (Ri + Re) times the mechanical one (the P_el/P_mech column equals it): it rises steeply
#   while Re is comparable with Ri = 0.3 ohm and saturates towards eta = 0.9 of the mechanical power.
#   For the power alone, more Re is always better.
# * **But a larger Re means less damping.** c = r^2 Kt Ke / ((Ri + Re) eta) falls like 1/(Ri + Re):
#   at large Re the wheel-hop and body modes are less damped, and the tyre-force fluctuation (xi) and
#   the body acceleration (a_wz) grow. Very small Re is bad too (below 0.3 ohm, c above 7000 N s/m,
#   the front xi_rms passes 0.25): the damper locks the wheel to the body, and the body takes the
#   road's short waves, so xi and a_wz have a
#   minimum in between (xi near 1-3 ohm, a_wz at the CoG near 6 ohm).
# * **Which constraint binds.** With equal front and rear resistances the rear road-holding index
#   binds first: xi_rms rear reaches 0.25 at Re = 10.2 ohm (c = 416 N s/m at both axles, against the
#   report's 4550 / 6960 N s/m), where the optimum sits, with 89.2 ± 3.1 W delivered (102 W
#   mechanical, load fraction 0.874). The front xi_rms is then 0.23 (it would reach 0.25 only near
#   12.5 ohm), and the constrained CoG a_wz, 0.42 m/s^2, is a quarter of its 1.6 m/s^2 limit. Above
#   the axles a_wz is much larger (pitch and roll add to the heave there): it passes 1.6 m/s^2 near
#   9.5 ohm (rear) and 10.5 ohm (front), so `awz_points=("CoG", "front", "rear")` would bind at about
#   the same resistance. Beyond the
#   limit little is to be had: 20 ohm would give 89.9 W.
# * **The transmission ratio.** With r free the damping and the load fraction are decoupled
#   (c depends on r^2 / (Ri + Re)): a larger Re raises the load fraction and a larger r restores
#   the damping, so the optimiser moves towards the largest Re and ratio the box and the xi
#   constraint allow (printed above); what is left to gain is small, because the load fraction at
#   the resistance-only optimum is already close to its ceiling eta = 0.9. The rotor speed r v and
#   the inductive roll-off (p r v L / R) set the practical limits of a finer lead.
# * **Monte-Carlo caveat.** The optimum is that of the sample-average problem on these road seeds
#   (common random numbers make it smooth and deterministic); the constraint values carry the
#   standard errors shown, so a limit met at the optimum is met on these seeds, not with certainty
#   on every road (more seeds and longer runs move the binding resistance by about its sem).

# %%
print(f"notebook run time {time.perf_counter() - T_START:.0f} s ({'quick' if QUICK else 'full'} mode)")
