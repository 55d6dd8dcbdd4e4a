"""The report's one-at-a-time sweeps (Figs. 23-27, ``REPORT_SWEEPS``) with their AD tangents and
the quoted ratios beside ours: run by the ``sensitivity`` stage of ``reproduce`` and by
``ehsa-jax sensitivity --sweeps``."""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from pathlib import Path

from .._format import format_pm
from .._io import atomic_write_text, write_json
from .._quotes import REPORT_QUOTES, REPORT_SWEEPS, SWEEP_MARKS, SWEEP_TITLES


def _scaled(car, parameter: str, factor: float):
    """``car`` with the leaf ``parameter`` (a dotted name of ``parameter_names``) times ``factor``."""
    import equinox as eqx

    *path, leaf = parameter.split(".")
    return eqx.tree_at(lambda c: getattr(functools.reduce(getattr, path, c), leaf), car, replace_fn=lambda x: x * factor)


def stable_dt(cars: dict, figures, dt: float, duration: float, wk: str) -> float:
    """The largest dt / k (k = 1, 2, ...; a divisor of ``duration``) at which RK4 is stable for
    every swept car (Fig. 26's light front wheels need a shorter step than the default)."""
    from ..comfort import wk_filter
    from .._simulate import check_dt
    from .._validate import InputError
    from ..vehicle import corner_model

    wkf = wk_filter(wk)
    models = [corner_model(_scaled(cars[REPORT_SWEEPS[n]["damper"]], REPORT_SWEEPS[n]["parameter"], f))
              for n in figures for f in REPORT_SWEEPS[n]["factors"]]
    for k in range(1, 33):
        step = dt / k
        n_steps = round(duration / step)
        if not math.isclose(n_steps * step, duration, rel_tol=1e-9, abs_tol=1e-12):
            continue
        try:
            for m in models:
                check_dt(m, wkf, step)
        except InputError:
            continue
        return step
    raise InputError(f"dt: no step dt/k (k <= 32, a divisor of duration = {duration:g} s) is stable for the swept cars")


def _tangent_source_ok(src, params, outputs, seed_ids, duration, step, kw) -> bool:
    import numpy as np

    if src is None or not all(p in src.parameters for p in params) or not all(o in src.outputs for o in outputs):
        return False
    inp = src.inputs
    same = dict(dt=1e-3, warmup=2.0, wk="iso2631", dtype="float32")
    return (np.array_equal(np.asarray(src.seeds), seed_ids) and math.isclose(inp["duration_s"], duration)
            and math.isclose(inp.get("dt", same["dt"]), step)
            and all(inp.get(k, same[k]) == kw.get(k, same[k]) for k in ("warmup", "wk", "dtype")))


def report_sweeps(cars: dict, speed: float, gd: float, *, figures=None, seeds: int = 16, seed: int = 0,
                  duration: float = 50.0, dt: float = 1e-3, reuse: dict | None = None, log=None, **kw):
    """The report's Figs. 23-27 (``REPORT_SWEEPS``) at ``speed`` (m/s) and ``gd`` (m^3).

    ``cars`` maps a damper kind ("table", "linear") to the vehicle with those dampers (each
    figure's own, as REPORT_SWEEPS gives it). All sweeps run on the same ``seeds`` common road
    seeds at one time step (``dt`` or the largest dt / k that every swept car needs) and one
    batch width (so the compiled simulator is shared); the AD tangents come from one forward
    sensitivity per damper kind, or from ``reuse[kind]`` (a ``SensitivityResult``) when it
    was computed on the same seeds, duration and step. Returns ({figure: OneAtATimeResult}, dt).
    """
    import numpy as np

    from .. import analysis as gradients

    figures = list(figures or REPORT_SWEEPS)
    step = stable_dt(cars, figures, dt, duration, kw.get("wk", "iso2631"))
    kw = dict(kw, dt=step)
    batch = min(int(kw.pop("batch_size", 128)), seeds * min(len(REPORT_SWEEPS[n]["factors"]) for n in figures))
    results = {}
    for name in figures:
        sw = REPORT_SWEEPS[name]
        t0 = time.perf_counter()
        results[name] = gradients.one_at_a_time(cars[sw["damper"]], sw["parameter"], speed, gd, factors=sw["factors"],
                                                seeds=seeds, seed=seed, duration=duration, gradient=False,
                                                batch_size=batch, **kw)
        if log:
            log(f"sweep {name} ({sw['parameter']}, {sw['damper']} dampers): {time.perf_counter() - t0:.1f} s")
    seed_ids = np.arange(seed, seed + seeds)
    for damper in dict.fromkeys(REPORT_SWEEPS[n]["damper"] for n in figures):
        names = [n for n in figures if REPORT_SWEEPS[n]["damper"] == damper]
        params = tuple(dict.fromkeys(REPORT_SWEEPS[n]["parameter"] for n in names))
        outputs = results[names[0]].outputs
        src = (reuse or {}).get(damper)
        if not _tangent_source_ok(src, params, outputs, seed_ids, duration, step, kw):
            t0 = time.perf_counter()
            src = gradients.sensitivity(cars[damper], speed, gd, parameters=params, seeds=seeds, seed=seed,
                                        duration=duration, mode="forward", **kw)
            if log:
                log(f"sweep tangents ({damper} dampers, {len(params)} parameters): {time.perf_counter() - t0:.1f} s")
        e, es = src.elasticity, src.elasticity_sem
        for n in names:
            o = results[n]
            j = src.parameters.index(REPORT_SWEEPS[n]["parameter"])
            idx = [src.outputs.index(out) for out in o.outputs]
            results[n] = dataclasses.replace(o, elasticity=np.asarray(e)[idx, j], elasticity_sem=np.asarray(es)[idx, j])
    return results, step


def _why(fig, factor, metric, point, report, ours, sem, res) -> str:
    """One line on why our ratio differs from the report's quoted one ("" when they agree)."""
    if abs(ours - report) <= max(2.0 * sem, 0.02 * abs(report)):
        return ""
    param = REPORT_SWEEPS[fig]["parameter"]
    if metric == "awz_m_s2" and ("awz_m_s2", "CoG") in res.outputs:
        cog = res.at(factor, "awz_m_s2", "CoG")[0]
        if abs(cog - report) < abs(ours - report) / 2:
            return (f"ours at the CoG is {cog:.2f}, the report's value: its 'chassis acceleration' is the body heave "
                    "at the CoG; above the axle pitch and roll (inertias kept nominal) dilute it")
    if metric == "power_mean_W" and param.startswith("tyre_rate") and point == param.rsplit("_", 1)[-1]:
        return (f"ours follows the quarter-car law P ∝ k_t ({factor:g}^1 = {factor:g}); the report's is one road, "
                "its RMS power, at an unstated speed and roughness")
    if metric == "power_mean_W" and param == "damper_front.coefficient":
        return ("quarter-car law: P independent of c; the report's (Simulink, one road, RMS power) moves more, "
                "which it puts down to its white noise")
    if metric == "power_mean_W":
        return "the report's is one road's RMS power at an unstated speed and roughness; ours: mean power, many seeds"
    return "the report's sweep is one road at an unstated speed and roughness; small effects are within its noise"


def quote_rows(results: dict) -> list[dict]:
    """Every ``gradients.REPORT_QUOTES`` ratio of the swept figures: the report's, ours (ratio ±
    sem over common seeds), the AD tangent prediction 1 + E (f - 1) and a one-line why."""
    rows = []
    for fig, factor, metric, point, report in REPORT_QUOTES:
        res = results.get(fig)
        if res is None:
            continue
        r, s = res.at(factor, metric, point)
        o = res.outputs.index((metric, point))
        e = float(res.elasticity[o]) if res.elasticity is not None else math.nan
        es = float(res.elasticity_sem[o]) if res.elasticity_sem is not None else math.nan
        rows.append(dict(figure=fig, parameter=REPORT_SWEEPS[fig]["parameter"], damper=REPORT_SWEEPS[fig]["damper"],
                         factor=float(factor), metric=metric, point=point, report=float(report), ours=r, ours_sem=s,
                         tangent=1.0 + e * (factor - 1.0), tangent_sem=es * abs(factor - 1.0), elasticity=e,
                         elasticity_sem=es, why=_why(fig, factor, metric, point, report, r, s, res)))
    return rows


def sweeps_markdown(rows: list[dict], results: dict, *, speed: float, gd: float, dt: float, files=None) -> str:
    """sweeps.md: the report's quoted ratios against ours and the AD tangents."""
    import numpy as np

    from ..road import classify

    any_res = next(iter(results.values()))
    n_seeds = any_res.values.shape[-1]
    n_ok = int(np.sum(~np.any(np.asarray(any_res.failed), axis=0)))
    lines = ["# Figs. 23-27: one-at-a-time sweeps against the report's quoted ratios (section 7.2)", "",
             f"Operating point {speed * 3.6:.4g} km/h, Gd(n0) = {gd:.4g} m^3 (ISO 8608 class {classify(gd)}); "
             f"{n_seeds} common road seeds ({n_ok} finite in every run) x {any_res.inputs.get('duration_s', math.nan):g} s, "
             f"dt = {dt:g} s. Ratio = metric / its nominal value, mean ± sem over seeds (paired); "
             "tangent = 1 + E (f - 1) with the AD elasticity E at the nominal point, same seeds. "
             "Power: mean F v per damper (the report: RMS power); 'front' = mean of the two front corners.", "",
             "| figure | parameter | factor | metric [point] | report | ehsa-jax | AD tangent | why they differ |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['figure']} | {r['parameter']} | {r['factor']:g} | {r['metric']} [{r['point']}] | "
                     f"{r['report']:g} | {format_pm(r['ours'], r['ours_sem'])} | {format_pm(r['tangent'], r['tangent_sem'])} | "
                     f"{r['why'].replace('|', '/')} |")
    if files:
        lines += ["", "Figures: " + ", ".join(f"[{Path(f).name}]({f})" for f in files)]
    return "\n".join(lines) + "\n"


def write_sweeps(results: dict, rows: list[dict], out: Path, *, speed: float, gd: float, dt: float, rel=None) -> list[Path]:
    """fig23.png ... fig27.png, fig23.json ..., sweeps.md and sweeps.json in ``out``."""
    from ..plots import plot_one_at_a_time

    written, figs = [], []
    for name, res in results.items():
        sw = REPORT_SWEEPS[name]
        quotes = [(r["factor"], r["metric"], r["point"], r["report"]) for r in rows if r["figure"] == name]
        title = f"{SWEEP_TITLES.get(name, name)} ({sw['parameter']}, {sw['damper']} dampers)"
        png = Path(plot_one_at_a_time(res, out / f"{name}.png", mark=SWEEP_MARKS.get(name), title=title, report=quotes))
        doc = dict(res.to_json(), figure=name, damper=sw["damper"], title=title, dt_s=dt,
                   report_quotes=[r for r in rows if r["figure"] == name])
        written += [png, write_json(out / f"{name}.json", doc)]
        figs.append(png)
    names = [rel(p) if rel else p.name for p in figs]
    md = out / "sweeps.md"
    text = sweeps_markdown(rows, results, speed=speed, gd=gd, dt=dt, files=names)
    atomic_write_text(md, text)
    written += [md, write_json(out / "sweeps.json", dict(speed_m_s=speed, gd_m3=gd, dt_s=dt, quotes=rows))]
    return written
