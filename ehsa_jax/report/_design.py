"""Stage ``design``: the EHSA generator load that maximises the electrical power within the
comfort and road-holding limits (``ehsa_jax.optimise_ehsa``), with the power-vs-resistance figure."""

from __future__ import annotations

from .._constants import COMFORT_LIMIT_M_S2, XI_RMS_MAX
from .._io import write_csv, write_json
from .._quotes import REPORT_HARVEST_W
from ._sensitivity import SENS_GD_M3, SENS_SPEED_KMH
from ._stages import Context, Entry, car_signature




DESIGN_AWZ_LIMIT = COMFORT_LIMIT_M_S2
"""Comfort limit of the design stage on a_wz at the CoG, m/s^2 (the report's)."""


def _design_car(ctx: Context):
    from ..vehicle import load_vehicle

    return load_vehicle(ctx.vehicle_spec, damper="ehsa")


def design_params(ctx: Context) -> dict:
    """The full run designs with the control variate (issue 17; ``benchmarks/bench_reproduce_cv.py``:
    4 seeds x 10 s gave a 160x smaller sem of the optimum's power than the 16 plain seeds x 30 s
    used before); ``--quick`` stays plain (a check of the pipeline, compiled fast)."""
    q = ctx.quick
    cv = not q and ctx.n_seeds(4, 4) >= 3
    return dict(vehicle=car_signature(ctx.vehicle_spec, _design_car(ctx)), speed_kmh=SENS_SPEED_KMH,
                gd_m3=SENS_GD_M3, awz_limit_m_s2=DESIGN_AWZ_LIMIT, xi_rms_max=XI_RMS_MAX,
                seeds=max(2, ctx.n_seeds(4, 4)), control_variate=cv,
                duration_s=5.0 if q else 10.0, n_scan=6 if q else 12, resistance_range_ohm=[0.05, 20.0],
                variables=["external_resistance"], barrier=[1e-2, 1e-3] if q else [1e-2, 1e-3, 1e-4],
                max_steps=30 if q else 60, dtype="float32" if q else "float64")


def design_run(ctx: Context) -> list[Entry]:
    from ..analysis import optimise_ehsa
    from ..plots import plot_design
    from ..road import classify

    p = design_params(ctx)
    car = _design_car(ctx)
    res = optimise_ehsa(car, p["speed_kmh"] / 3.6, p["gd_m3"], variables=tuple(p["variables"]),
                        resistance_range=tuple(p["resistance_range_ohm"]), awz_limit=p["awz_limit_m_s2"],
                        xi_rms_max=p["xi_rms_max"], seeds=p["seeds"], duration=p["duration_s"], n_scan=p["n_scan"],
                        barrier=tuple(p["barrier"]), max_steps=p["max_steps"], dtype=p["dtype"], batch_size=p["seeds"],
                        control_variate=p["control_variate"])
    out = ctx.folder
    js = write_json(out / "design.json", res.to_json())
    png = plot_design(res, out / "design.png")
    sc = res.scan
    csv_path = write_csv(out / "design_scan.csv", list(sc), [list(r) for r in zip(*sc.values())])
    files = ctx.files(png, js, csv_path)
    run = (f"{p['seeds']} seeds x {p['duration_s']:g} s at {p['speed_kmh']:g} km/h, class {classify(p['gd_m3'])}"
           + (", control-variate estimates" if p["control_variate"] else ""))
    d = car.damper_front
    eta = float(d.efficiency)
    r_opt = res.optimum.get("external_resistance_ohm")
    ri = float(d.internal_resistance)
    pe, pm = res.power_electrical_W, res.power_mechanical_W
    entries = [
        Entry("optimum external load resistance R_e (all four generator dampers)", None, r_opt,
              f"not in the report (it studies the dissipated power); log-barrier BFGS on {run}", "ohm", files=files),
        Entry("electrical power per damper at the optimum", REPORT_HARVEST_W, pe["mean"] / 4,
              f"the report: 30 % of its largest dissipated power (Table 10, at the cut-off roughness); ours: generator "
              f"model, load fraction R_e/(R_i+R_e) = {r_opt / (ri + r_opt):.2f} x efficiency {eta:g} at {run}"
              if r_opt else f"ours at {run}", "W", pe["sem"] / 4, files),
        Entry("mechanical (dissipated) power per damper at the optimum", None, pm["mean"] / 4,
              f"electrical / mechanical = {pe['mean'] / pm['mean']:.2f}", "W", pm["sem"] / 4, files),
    ]
    for k, c in res.constraints.items():
        unit = "m/s^2" if k.startswith("awz") else ""
        binding = c["value"] >= 0.97 * c["limit"]
        entries.append(Entry(f"{k} at the optimum (limit {c['limit']:.3g})", c["limit"], c["value"],
                             ("binding: it ends the gain in power" if binding else "not binding") +
                             ("" if c["value"] <= c["limit"] else "; BROKEN"), unit, c["sem"], files))
    return entries
