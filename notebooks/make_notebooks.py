"""Build the notebooks from their cells (run: python notebooks/make_notebooks.py [--execute]).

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
cal = M.calibrate_roughness(car, s["speed_mean_m_s"], target, seeds=8 if QUICK else 64, duration=10.0 if QUICK else 100.0)
print(f"Gd = {cal['gd_m3']:.3g} ± {cal['gd_sem_m3']:.2g} m^3 (class {cal['iso_class']}) in {cal['iterations']} simulations")
r = cal["result"]
print("simulated front mean power", r.mean("power_mean_W")[:2].mean(), "W; RMS power", r.mean("power_rms_W")[:2].mean(), "W")
print("the report's own numbers: 0.0301 m/s, Gd 6.4e-6 m^3, '8.3 W' (an RMS of the power)")"""),
    ],
}


def build(execute: bool = False):
    for name, cells in NOTEBOOKS.items():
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
    build(execute="--execute" in sys.argv)
