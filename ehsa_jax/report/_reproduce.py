"""``ehsa-jax reproduce --out DIR``: the report's simulation study, in one command.

    ehsa-jax reproduce --out DIR [--quick] [--vehicle sunswift-vii|FILE.toml] [--seeds N]

runs the *stages* of ``STAGES`` in order. Each stage writes its figures (PNG) and tables
(CSV + JSON) into ``DIR/<stage>/`` and returns report entries (``Entry``): a quantity, the
report's value, ours, a one-line reason for the difference, and the files behind it. At the
end ``DIR/report.md`` (headings, embedded figures, a table "quantity | report | ehsa-jax |
why they differ" per stage) and ``DIR/report.json`` are written, and the path of report.md
is printed.

Stages (the report's figure and table numbers):

* ``static``: Fig. 12, static check (left wheels raised 0.5 m) and static loads/deflections;
* ``road``: Figs. 14 and 19, road profile with the rear delay and its spatial PSD vs ISO 8608;
* ``wk``: Fig. 18, the Wk weighting filters against the ISO 2631-1 table;
* ``cutoff``: Table 10 and Figs. 20-22, cut-off roughness per speed (``studies.cutoff_study``)
  and power against roughness and speed (``studies.sweep_study``);
* ``calibration``: section 8.3, the roughness that gives the logged RMS front damper velocity
  (``ehsa_jax.calibrate``: Newton on ln Gd with the AD slope);
* ``sensitivity``: section 7.2, Figs. 23-27 by one-at-a-time sweeps (``one_at_a_time``, each
  figure's dampers; Fig. 27 linear) with their AD tangents, every quoted ratio against ours,
  and the elasticities of every parameter by AD (``ehsa_jax.sensitivity``, in ``gradients.py``);
* ``design``: the EHSA generator load that maximises the electrical power within the comfort
  and road-holding limits (``ehsa_jax.optimise_ehsa``), with the power-vs-resistance figure.

**Re-runs.** A finished stage writes ``DIR/<stage>/done.json`` (atomically) with its entries
and the arguments that determine its results (``Stage.args``: the stage's concrete settings
and the vehicle's parameters). A re-run with the same arguments reuses the stage; with other
arguments (``--seeds``, ``--quick``, another vehicle) it runs again. The Monte Carlo studies
also keep their finished chunks, so an interrupted full run resumes inside the cut-off stage.
Progress: one line per stage on stderr, and the studies' progress bars.

**Cost** (this project's 2-core CPU, float32, dt = 1 ms): the full default run took 6 min
26 s (2.4 GB peak RSS): cut-off study (8 speeds x 256 seeds x 100 s, the Fig. 20-22 sweeps)
138 s, sensitivity (64 seeds x 50 s elasticities, five sweeps of 16 seeds x 50 s at 0.5 ms)
136 s, design (16 seeds x 30 s, float64 BFGS) 80 s, calibration (64 seeds x 100 s) 22 s, the
rest 5 s. ``--quick`` (a few seeds, short runs) takes 1-3 minutes, mostly compiling (about
a minute with the JAX compilation cache of an earlier run).

**Adding a stage.** Write ``params(ctx) -> dict`` (JSON-ready settings, SI, including
``ctx.vehicle_signature()`` if the vehicle matters) and ``run(ctx) -> list[Entry]`` that
writes into ``ctx.folder`` and lists its files relative to ``ctx.out`` (``ctx.rel``), then
``STAGES.append(Stage("name", "title", run, params))``. The order of ``STAGES`` is the
order of the report. Bump ``Stage.version`` when a stage's code changes its results, so that
folders finished by the old code run it again. Speeds in the report are km/h; everything else is SI.

Building the parser imports nothing heavy; JAX and the simulator load when the command runs.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable

from .._cache import enable_compilation_cache as _enable_compilation_cache
from .._format import format_pm
from ..cli._main import PRESET_VEHICLES, _count, _load_vehicle

__all__ = ["Entry", "Stage", "Context", "STAGES", "run_stages", "write_report", "ISO2631_WK_TABLE", "add_parser"]

REPORT_SPEEDS_KMH = (10.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0)  # = studies.REPORT_SPEEDS_KMH

ISO2631_WK_TABLE = (
    (0.1, 0.0312), (0.125, 0.0486), (0.16, 0.079), (0.2, 0.121), (0.25, 0.182), (0.315, 0.263),
    (0.4, 0.352), (0.5, 0.418), (0.63, 0.459), (0.8, 0.477), (1.0, 0.482), (1.25, 0.484),
    (1.6, 0.494), (2.0, 0.531), (2.5, 0.631), (3.15, 0.804), (4.0, 0.967), (5.0, 1.039),
    (6.3, 1.054), (8.0, 1.036), (10.0, 0.988), (12.5, 0.902), (16.0, 0.768), (20.0, 0.636),
    (25.0, 0.513), (31.5, 0.405), (40.0, 0.314), (50.0, 0.246), (63.0, 0.186), (80.0, 0.132),
    (100.0, 0.0887), (125.0, 0.054), (160.0, 0.0285), (200.0, 0.0152), (250.0, 0.0079),
    (315.0, 0.00398), (400.0, 0.00195),
)
"""ISO 2631-1:1997 Table 3: (nominal one-third-octave frequency in Hz, Wk), 0.1-400 Hz."""


# --------------------------------------------------------------------------------------
# entries, stages, context


@dataclasses.dataclass(frozen=True)
class Entry:
    """One row of the report: a quantity, the report's value and ours.

    ``report``/``ours``: a number (in ``unit``), a short text, or None (not given);
    ``ours_sem``: the standard error (or the stated spread) of ours, same unit; ``why``: one
    line on why they differ (empty when they agree); ``files``: figures and tables behind
    the row, relative to the report folder.
    """

    title: str
    report: float | str | None
    ours: float | str | None
    why: str = ""
    unit: str = ""
    ours_sem: float | None = None
    files: tuple[str, ...] = ()

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["files"] = list(self.files)
        return {k: _num(v) for k, v in d.items()}

    @classmethod
    def from_json(cls, d: dict) -> "Entry":
        return cls(**dict(d, files=tuple(d.get("files", ()))))


@dataclasses.dataclass(frozen=True)
class Context:
    """What every stage sees: the report folder ``out``, the ``quick`` flag, the vehicle
    (``vehicle_spec`` as given, ``vehicle`` loaded), ``seeds`` (--seeds, None: each stage's
    default), ``progress`` (progress bars of long stages on stderr), ``log`` (one line to
    stderr) and ``stage`` (the name of the stage being run; set by ``run_stages``)."""

    out: Path
    quick: bool = False
    vehicle_spec: str = "sunswift-vii"
    vehicle: Any = None
    seeds: int | None = None
    progress: bool = True
    log: Callable[[str], None] = lambda msg: print(msg, file=sys.stderr, flush=True)
    stage: str = ""

    @property
    def folder(self) -> Path:
        """The stage's output folder, ``out/<stage>``."""
        return self.out / self.stage

    def rel(self, path) -> str:
        """``path`` relative to ``out`` (POSIX), as written in report.md."""
        return Path(path).resolve().relative_to(self.out.resolve()).as_posix()

    def n_seeds(self, full: int, quick: int) -> int:
        """Road seeds of a stage: --seeds if given, else ``quick`` or ``full``."""
        return int(self.seeds) if self.seeds is not None else (quick if self.quick else full)

    def vehicle_signature(self) -> dict:
        """The vehicle's type and parameters (changing any reruns the stages that use it)."""
        from ..studies import vehicle_signature

        return dict(spec=self.vehicle_spec, **vehicle_signature(self.vehicle))


@dataclasses.dataclass(frozen=True)
class Stage:
    """A step of the reproduction: ``run(ctx)`` writes into ``ctx.folder`` and returns its
    entries; ``args(ctx)`` is the JSON-ready dict of everything its results depend on (equal
    args: the finished stage is reused); ``version``: bump it when ``run`` changes."""

    name: str
    title: str
    run: Callable[[Context], list[Entry]]
    args: Callable[[Context], dict]
    version: int = 1


def _num(x):
    """JSON-ready value: numpy scalars to Python, NaN/inf to None."""
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, (list, tuple)):
        return [_num(v) for v in x]
    if isinstance(x, dict):
        return {str(k): _num(v) for k, v in x.items()}
    try:
        f = float(x)
    except (TypeError, ValueError):
        return x
    if isinstance(x, int) or (hasattr(x, "dtype") and getattr(x.dtype, "kind", "") in "iu"):
        return int(x)
    return f if math.isfinite(f) else None


def _canonical(args: dict) -> dict:
    """The args as they read back from JSON (tuples -> lists, floats to 10 digits)."""
    def canon(x):
        x = _num(x)
        if isinstance(x, float):
            return float(f"{x:.10g}")
        if isinstance(x, list):
            return [canon(v) for v in x]
        if isinstance(x, dict):
            return {k: canon(v) for k, v in x.items()}
        return x

    return json.loads(json.dumps(canon(args), sort_keys=True))


def _atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then ``os.replace`` it."""
    from ..studies._studies import _atomic_text  # one implementation (imported late: the parser stays light)

    _atomic_text(Path(path), text)


def _write_json(path: Path, obj) -> Path:
    _atomic_write_text(path, json.dumps(_num(obj), indent=2, allow_nan=False) + "\n")
    return Path(path)


def _write_csv(path: Path, header, rows) -> Path:
    from ..studies._studies import _csv_text

    _atomic_write_text(path, _csv_text(list(header), [[_num(v) if not isinstance(v, float) else v for v in r] for r in rows]))
    return Path(path)


def _write_table(folder: Path, stem: str, header, rows, meta: dict | None = None) -> tuple[Path, Path]:
    """``stem.csv`` and ``stem.json`` (``{"columns", "rows", **meta}``) in ``folder``."""
    csv_path = _write_csv(folder / f"{stem}.csv", header, rows)
    doc = dict(meta or {}, columns=list(header), rows=[dict(zip(header, r)) for r in rows])
    return csv_path, _write_json(folder / f"{stem}.json", doc)


# --------------------------------------------------------------------------------------
# running the stages, reuse


def _load_done(folder: Path) -> dict | None:
    try:
        doc = json.loads((folder / "done.json").read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and "args" in doc and "entries" in doc else None


def run_stages(ctx: Context, stages: list[Stage] | None = None) -> list[dict]:
    """Run (or reuse) each stage; returns one record per stage: name, title, reused,
    elapsed_s, args and entries (``Entry``). One line per stage goes to ``ctx.log``."""
    stages = STAGES if stages is None else stages
    records = []
    for k, stage in enumerate(stages, 1):
        sctx = dataclasses.replace(ctx, stage=stage.name)
        args = _canonical(dict(stage.args(sctx), stage_version=stage.version))
        folder = sctx.folder
        done = _load_done(folder)
        entries = None
        if done is not None and done["args"] == args:
            entries = [Entry.from_json(e) for e in done["entries"]]
            if all((ctx.out / f).is_file() for e in entries for f in e.files):
                ctx.log(f"reproduce [{k}/{len(stages)}] {stage.name}: reused (computed in {done.get('elapsed_s', 0):.1f} s)")
                records.append(dict(name=stage.name, title=stage.title, reused=True,
                                    elapsed_s=done.get("elapsed_s"), args=args, entries=entries))
                continue
        folder.mkdir(parents=True, exist_ok=True)
        try:
            (folder / "done.json").unlink()  # an interrupted run must not look finished
        except FileNotFoundError:
            pass
        t0 = time.perf_counter()
        entries = list(stage.run(sctx))
        elapsed = time.perf_counter() - t0
        _write_json(folder / "done.json", dict(stage=stage.name, title=stage.title, elapsed_s=elapsed, args=args,
                                               entries=[e.to_json() for e in entries]))
        ctx.log(f"reproduce [{k}/{len(stages)}] {stage.name}: {elapsed:.1f} s")
        records.append(dict(name=stage.name, title=stage.title, reused=False, elapsed_s=elapsed, args=args, entries=entries))
    return records


def _cell(value, sem=None, unit="") -> str:
    if value is None:
        text = "-"
    elif isinstance(value, str):
        text = value
    elif sem is not None:
        text = format_pm(float(value), float(sem))
    else:
        text = f"{float(value):.4g}"
    return text.replace("|", "\\|").replace("\n", " ")


def write_report(ctx: Context, records: list[dict], command: str = "") -> tuple[Path, Path]:
    """``report.md`` and ``report.json`` in ``ctx.out`` from the stage records."""
    lines = ["# ehsa-jax reproduction of the report's simulation study", ""]
    lines.append(f"Command: `{command or 'ehsa-jax reproduce'}`; vehicle `{ctx.vehicle_spec}`; "
                 f"{'quick mode (few seeds, short runs: a check of the pipeline, not the numbers)' if ctx.quick else 'full study'}. "
                 "Report = M. Keller's thesis (UNSW, 2023); its Gd is in its eq. (13) convention (x2 = ISO 8608), "
                 "ours is ISO 8608. Power: mean F_d v_d per damper unless stated.")
    lines.append("")
    doc = dict(command=command, quick=ctx.quick, vehicle=ctx.vehicle_spec, seeds=ctx.seeds, stages=[])
    for k, r in enumerate(records, 1):
        entries = r["entries"]
        files = list(dict.fromkeys(f for e in entries for f in e.files))
        figures = [f for f in files if f.lower().endswith((".png", ".svg"))]
        tables = [f for f in files if f not in figures]
        how = "reused" if r["reused"] else "computed"
        elapsed = r.get("elapsed_s")
        lines += [f"## {k}. {r['title']} (`{r['name']}`)", "",
                  f"_{how}{'' if elapsed is None else f', {elapsed:.1f} s'}; files in `{r['name']}/`_", ""]
        for f in figures:
            lines += [f"![{Path(f).stem}]({f})", ""]
        if tables:
            lines += ["Tables: " + ", ".join(f"[{Path(f).name}]({f})" for f in tables), ""]
        lines += ["| quantity | report | ehsa-jax | why they differ |", "|---|---|---|---|"]
        for e in entries:
            q = e.title + (f" ({e.unit})" if e.unit else "")
            lines.append(f"| {_cell(q)} | {_cell(e.report)} | {_cell(e.ours, e.ours_sem)} | {_cell(e.why or '')} |")
        lines.append("")
        doc["stages"].append(dict(name=r["name"], title=r["title"], reused=r["reused"], elapsed_s=elapsed,
                                  args=r["args"], figures=figures, tables=tables,
                                  entries=[e.to_json() for e in entries]))
    md = ctx.out / "report.md"
    _atomic_write_text(md, "\n".join(lines))
    js = _write_json(ctx.out / "report.json", doc)
    return md, js


# --------------------------------------------------------------------------------------
# figures (matplotlib, Agg)


def _plt():
    from ..plots import _plots as plots  # noqa: F401  (selects the Agg backend)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    plt = _plt()
    try:
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)


# --------------------------------------------------------------------------------------
# stage: static (Fig. 12)


def _static_args(ctx: Context) -> dict:
    return dict(vehicle=ctx.vehicle_signature(), lift_left_m=0.5)


def _static_run(ctx: Context) -> list[Entry]:
    import jax
    import numpy as np

    from ..vehicle import GRAVITY, corner_model, static_equilibrium

    car = ctx.vehicle
    lift = 0.5
    with jax.enable_x64(True):
        zg = np.array([lift, 0.0, lift, 0.0])  # FL, FR, RL, RR: both left wheels raised
        q = np.asarray(static_equilibrium(car, zg), dtype=float)[:, 0]
        m = corner_model(car, jax.numpy.float64)
        load = np.asarray(m.static_load, dtype=float)[:, 0]
        m_u = np.asarray(m.unsprung_mass, dtype=float)[:, 0]
        k_w = np.asarray(m.wheel_rate, dtype=float)[:, 0]
        k_t = np.asarray(m.tyre_rate, dtype=float)[:, 0]
        mr = np.asarray(m.motion_ratio, dtype=float)[:, 0]
    corners = m.corners
    ll, lr = float(car.l_left), float(car.l_right)
    heave_expected = lift * lr / (ll + lr)
    roll_expected = lift / (ll + lr)
    sprung = load - m_u * GRAVITY
    susp = sprung / k_w  # static spring compression at the wheel, m
    tyre = load / k_t
    out = ctx.folder
    rows = [[c, load[i], sprung[i], m_u[i] * GRAVITY, 1e3 * susp[i], 1e3 * susp[i] / mr[i], 1e3 * tyre[i]]
            for i, c in enumerate(corners)]
    t1 = _write_table(out, "static_corners", ["corner", "static_tyre_load_N", "sprung_share_N", "unsprung_weight_N",
                                              "spring_compression_at_wheel_mm", "spring_compression_at_damper_mm",
                                              "tyre_compression_mm"], rows, dict(gravity_m_s2=GRAVITY))
    dofs = ["heave_m", "pitch_rad", "roll_rad"] + [f"wheel_{c}_m" for c in corners]
    expected = [heave_expected, 0.0, roll_expected] + list(zg)
    t2 = _write_table(out, "fig12_check", ["dof", "expected", "ehsa_jax", "difference"],
                      [[d, e, float(v), float(v) - e] for d, e, v in zip(dofs, expected, q)],
                      dict(input="both left wheels raised 0.5 m (FL, RL), static equilibrium"))
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 4.2), constrained_layout=True)
    x = np.arange(len(corners))
    a1.bar(x, sprung, label="sprung share")
    a1.bar(x, m_u * GRAVITY, bottom=sprung, label="unsprung weight")
    a1.set_xticks(x, corners)
    a1.set_xlabel("corner")
    a1.set_ylabel("static tyre load W_i (N)")
    a1.set_title("static corner loads")
    a1.legend(fontsize=8)
    a1.grid(axis="y", alpha=0.3)
    a2.bar(x - 0.2, 1e3 * susp, width=0.4, label="suspension spring (at the wheel)")
    a2.bar(x + 0.2, 1e3 * tyre, width=0.4, label="tyre")
    a2.set_xticks(x, corners)
    a2.set_xlabel("corner")
    a2.set_ylabel("static compression (mm)")
    a2.set_title(f"static compression; Fig. 12 check (left wheels +{lift:g} m):\nheave {q[0]:.4g} m, "
                 f"roll {q[2]:.4g} rad, pitch {abs(q[1]):.2g} rad", fontsize=10)
    a2.legend(fontsize=8)
    a2.grid(axis="y", alpha=0.3)
    fig_path = _save(fig, out / "static.png")
    files = tuple(ctx.rel(p) for p in (fig_path, *t2, *t1))
    total_report = (572.0 + 4 * 70.0) * GRAVITY  # Table 1: car 572 kg + four 70 kg passengers
    wheel_err = float(np.max(np.abs(q[3:] - zg)))
    return [
        Entry("Fig. 12: body heave, both left wheels raised 0.5 m", 0.25, float(q[0]),
              "" if abs(q[0] - 0.25) < 1e-9 else f"this vehicle's track is not symmetric: 0.5 L_R/(L_L+L_R) = {heave_expected:.4g} m",
              "m", files=files),
        Entry("Fig. 12: body roll, same input", None, float(q[2]),
              f"the report states the heave only; geometry gives 0.5 m/(L_L+L_R) = {roll_expected:.4g} rad", "rad", files=files),
        Entry("Fig. 12: body pitch, same input", None, float(q[1]),
              "the report states the heave only; expected 0", "rad", files=files),
        Entry("Fig. 12: largest |wheel height - road input|", 0.0, wheel_err, "", "m", files=files),
        Entry("total static tyre load (Table 1: 572 kg car + 4 x 70 kg)", total_report, float(np.sum(load)),
              "" if abs(np.sum(load) / total_report - 1) < 1e-3 else "the vehicle's masses differ from Table 1", "N", files=files),
        Entry("front / rear axle share of the static load", None,
              f"{100 * (load[0] + load[1]) / load.sum():.1f} % / {100 * (load[2] + load[3]) / load.sum():.1f} %",
              "not in the report; from the CoG position (Table 1)", files=files),
    ]


# --------------------------------------------------------------------------------------
# stage: road (Figs. 14, 19)

ROAD_MAX_SEEDS = 16


def _road_params(ctx: Context) -> dict:
    return dict(gd_m3=16e-6, speed_kmh=20.0, seeds=min(ctx.n_seeds(16, 4), ROAD_MAX_SEEDS),
                duration_s=100.0 if ctx.quick else 200.0, dt_s=1e-3, wheelbase_m=float(ctx.vehicle.wheelbase),
                band_cycles_m=[0.05, 5.0], n_bands=7, segment_min_m=200.0)


def _road_run(ctx: Context) -> list[Entry]:
    import jax
    import numpy as np

    from ..plots import plot_road, welch_psd
    from ..road import DEFAULT_CUTOFF, N0, classify, filter_psd, profile

    p = _road_params(ctx)
    u, gd, dt = p["speed_kmh"] / 3.6, p["gd_m3"], p["dt_s"]
    with jax.enable_x64(True):
        t, front, rear = profile(np.arange(p["seeds"]), u, gd, p["duration_s"], dt, p["wheelbase_m"])
        iso_ratio_theory = lambda n: np.asarray(filter_psd(n, gd, DEFAULT_CUTOFF)) / (gd * (n / N0) ** -2)  # noqa: E731
    n_samp = t.size
    nperseg = min(2 ** math.ceil(math.log2(p["segment_min_m"] / (u * dt))), 2 ** int(math.log2(n_samp)))
    x = np.moveaxis(front, 1, -1).reshape(-1, n_samp)  # (tracks * seeds, samples)
    f, s = welch_psd(x, 1.0 / dt, nperseg)
    n, g_each = f / u, s * u  # per-profile spatial PSD, m^3
    g = g_each.mean(axis=0)
    lo, hi = p["band_cycles_m"]
    edges = np.geomspace(lo, hi, p["n_bands"] + 1)
    rows, per_band = [], []
    with np.errstate(divide="ignore"):
        ratio_bins = g_each / (gd * (n / N0) ** -2)  # (profiles, bins), PSD / ISO
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (n >= a) & (n < b)
        per_band.append(np.mean(ratio_bins[:, sel], axis=1))  # arithmetic means: unbiased
        rows.append([float(a), float(b), float(math.sqrt(a * b)), int(sel.sum()), float(np.mean(g[sel])),
                     float(np.mean(per_band[-1])), float(np.mean(iso_ratio_theory(n[sel])))])
    band_ratio = np.array([r[5] for r in rows])
    ratio_each = np.mean(per_band, axis=0)  # per profile: every band counts the same (log-spaced)
    ratio = float(np.mean(ratio_each))
    ratio_sem = float(np.std(ratio_each, ddof=1) / math.sqrt(ratio_each.size)) if ratio_each.size > 1 else 0.0
    out = ctx.folder
    tab = _write_table(out, "road_psd_bands", ["n_lo_cycles_m", "n_hi_cycles_m", "n_centre_cycles_m", "n_bins",
                                               "welch_psd_mean_m3", "ratio_to_iso", "ratio_to_iso_shape_filter_theory"],
                       rows, dict(gd_m3=gd, speed_kmh=p["speed_kmh"], profiles=int(x.shape[0]), nperseg=nperseg,
                                  fitted_gd_m3=ratio * gd, fitted_gd_sem_m3=ratio_sem * gd))
    # the first seed's profiles over the first 200 m, as the figure shows them
    show = u * t <= 200.0
    cols = [t[show], u * t[show], front[0, show, 0], front[1, show, 0], rear[0, show, 0], rear[1, show, 0]]
    prof = _write_csv(out / "road_profile.csv", ["t_s", "x_m", "left_m", "right_m", "rear_left_m", "rear_right_m"],
                      np.column_stack(cols).tolist())
    fig = Path(plot_road(t, front, rear, u, gd, out / "road.png", wheelbase=p["wheelbase_m"], nperseg=nperseg))
    plt = _plt()
    fg, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    keep = n > 0
    ax.semilogx(n[keep], g[keep] / (gd * (n[keep] / N0) ** -2), lw=0.6, color="0.6", label="Welch / ISO, every bin")
    ax.semilogx([r[2] for r in rows], band_ratio, "o-", color="C0", label=f"band means ({len(rows)} bands)")
    nn = np.geomspace(n[keep][0], n[keep][-1], 300)
    ax.semilogx(nn, iso_ratio_theory(nn), "--", color="C3", label=f"shape filter / ISO (cut-off {DEFAULT_CUTOFF:g} cycles/m)")
    ax.axvspan(lo, hi, color="C2", alpha=0.08, label=f"compared band {lo:g}-{hi:g} cycles/m")
    ax.set_ylim(0.0, 2.0)
    ax.set_xlabel("spatial frequency n (cycles/m)")
    ax.set_ylabel("PSD / ISO 8608 Gd(n) (-)")
    ax.set_title(f"road PSD against ISO 8608, Gd(n0) = {gd:.3g} m$^3$, {x.shape[0]} profiles")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8)
    fig2 = _save(fg, out / "road_psd_ratio.png")
    # rear input = front delayed by the wheelbase / u (Fig. 19)
    tau = p["wheelbase_m"] / u
    shift = int(round(tau / dt))
    corr = float(np.corrcoef(rear[0, shift:, :].ravel(), front[0, : n_samp - shift, :].ravel())[0, 1]) if shift < n_samp else math.nan
    files = tuple(ctx.rel(q) for q in (fig, fig2, *tab, prof))
    lo_theory = float(iso_ratio_theory(np.array([lo]))[0])
    return [
        Entry(f"Gd(n0) fitted to the road PSD over {lo:g}-{hi:g} cycles/m (Fig. 14: class A mean)", gd, ratio * gd,
              f"ISO 8608 law Gd(n) = Gd(n0)(n/0.1)^-2 in both; Welch scatter of {x.shape[0]} profiles; the 0.01 cycles/m cut-off "
              f"lowers the PSD by {100 * (1 - lo_theory):.0f} % at {lo:g} cycles/m", "m^3", ratio_sem * gd, files),
        Entry(f"road PSD / ISO 8608 over {lo:g}-{hi:g} cycles/m (mean of {len(rows)} log-spaced bands)", 1.0, ratio,
              "the report shows agreement by eye (Fig. 14); ours is measured", "", ratio_sem, files),
        Entry(f"road PSD / ISO 8608, range of {len(rows)} band means", "1 (Fig. 14)",
              f"{band_ratio.min():.3f} - {band_ratio.max():.3f}", "Welch scatter and the cut-off at the lowest band",
              files=files),
        Entry("ISO 8608 class of the fitted roughness", "A", classify(ratio * gd), "", files=files),
        Entry(f"Fig. 19: corr(rear left(t), front left(t - tau)), tau = (L_F+L_B)/u = {tau:.4g} s", 1.0, corr,
              "rear samples are exact bridge samples between front samples (delay not a multiple of dt)"
              if abs(corr - 1) > 1e-9 else "", "", files=files),
    ]


# --------------------------------------------------------------------------------------
# stage: wk (Fig. 18)


def _wk_args(ctx: Context) -> dict:
    return dict(table=[list(r) for r in ISO2631_WK_TABLE])


def _wk_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from ..comfort import WK_KINDS, wk_response
    from ..plots import plot_wk

    f = np.array([r[0] for r in ISO2631_WK_TABLE])
    ref = np.array([r[1] for r in ISO2631_WK_TABLE])
    mags = {k: np.abs(np.asarray(wk_response(k, f))) for k in WK_KINDS}
    err = {k: mags[k] / ref - 1.0 for k in WK_KINDS}
    out = ctx.folder
    header = ["f_hz", "iso_table"] + [f"wk_{k}" for k in WK_KINDS] + [f"rel_dev_{k}" for k in WK_KINDS]
    rows = [[float(f[i]), float(ref[i])] + [float(mags[k][i]) for k in WK_KINDS] + [float(err[k][i]) for k in WK_KINDS]
            for i in range(f.size)]
    tab = _write_table(out, "wk_table", header, rows, dict(source="ISO 2631-1:1997 Table 3 (nominal frequencies)"))
    fig1 = Path(plot_wk(out / "wk.png"))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    for k, style in zip(WK_KINDS, ("o-", "s--", "^:")):
        ax.loglog(f, mags[k] / ref, style, ms=3, label=k)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel("frequency f (Hz)")
    ax.set_ylabel("|Wk| / ISO 2631-1 table value (-)")
    ax.set_title("Wk filters relative to the ISO 2631-1 table (1 = exact)")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8)
    fig2 = _save(fig, out / "wk_deviation.png")
    files = tuple(ctx.rel(p) for p in (fig1, fig2, *tab))

    def worst(k, a, b):
        sel = (f >= a) & (f <= b)
        return 100 * float(np.max(np.abs(err[k][sel])))

    return [
        Entry("ISO 2631-1 analogue filter (iso2631): max |Wk/table - 1|, 0.1-400 Hz", None, worst("iso2631", 0.1, 400),
              "the report fits eq. (17) instead of using the standard's filter; residual: nominal vs exact band centres",
              "%", files=files),
        Entry("report eq. (17), 5th order: max |Wk/table - 1|, 0.2-31.5 Hz", "much better approximation (Fig. 18)",
              worst("eq17", 0.2, 31.5), "iirlpnorm fit of the report; a_wz changes by < 1 % (docs/reproduction.md)", "%",
              files=files),
        Entry("report eq. (17): max |Wk/table - 1|, 40-80 Hz", None, worst("eq17", 40, 80),
              f"high above the ride band, no 100 Hz band limit (x{mags['eq17'][-1] / ref[-1]:.0f} at 400 Hz); "
              "the body barely moves there", "%", files=files),
        Entry("report eq. (16), 2nd order: max |Wk/table - 1|, 0.5-80 Hz", "not a good approximation (Fig. 18)",
              worst("eq16", 0.5, 80), "", "%", files=files),
    ]


# --------------------------------------------------------------------------------------
# stage: cutoff (Table 10, Figs. 20-22)


def _gd_grid(lo: float, hi: float, n: int) -> list[float]:
    return [lo * (hi / lo) ** (k / (n - 1)) for k in range(n)]


def _cutoff_params(ctx: Context) -> dict:
    q = ctx.quick
    seeds = ctx.n_seeds(256, 4)
    return dict(
        vehicle=ctx.vehicle_signature(), speeds_kmh=list(REPORT_SPEEDS_KMH), seeds=seeds, sweep_seeds=ctx.n_seeds(64, 4),
        duration_s=10.0 if q else 100.0, dt_s=1e-3, warmup_s=2.0, tol=0.01, chunk_seeds=4 if q else 32,
        fig20_gd_m3=_gd_grid(4e-6, 512e-6, 5 if q else 15), fig22_gd_m3=[8e-6, 16e-6, 48e-6, 96e-6],
    )


def _study(run, folder: Path):
    """Run a chunked study in ``folder``; a folder left by other arguments is cleared first."""
    from ..studies import StudyError

    try:
        return run(folder)
    except StudyError:
        if not (folder / "study.json").is_file():
            raise
        shutil.rmtree(folder)
        return run(folder)


def _loglog_slopes(gd, mean, p_broken):
    """Slope of log P against log Gd per speed over the points where most seeds break nothing."""
    import numpy as np

    out = []
    for i in range(mean.shape[0]):
        ok = (p_broken[i] < 0.5) & np.isfinite(mean[i]) & (mean[i] > 0)
        out.append(float(np.polyfit(np.log(gd[ok]), np.log(mean[i, ok]), 1)[0]) if ok.sum() >= 2 else math.nan)
    return np.array(out)


def _cutoff_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from ..studies import _studies as studies
    from ..road import REPORT_PSD_FACTOR

    p = _cutoff_params(ctx)
    car, out = ctx.vehicle, ctx.folder
    speeds = np.asarray(p["speeds_kmh"]) / 3.6
    common = dict(duration=p["duration_s"], dt=p["dt_s"], warmup=p["warmup_s"], progress=ctx.progress,
                  label=f"{ctx.vehicle_spec} (its default dampers)")
    res = _study(lambda d: studies.cutoff_study(car, speeds, seeds=p["seeds"], tol=p["tol"], chunk_seeds=p["chunk_seeds"],
                                                out=d, **common), out / "table10")
    written = studies.write_cutoff_outputs(res, out / "table10")
    sweep_kw = dict(common, seeds=p["sweep_seeds"], chunk_seeds=min(32, p["sweep_seeds"]))
    s20 = _study(lambda d: studies.sweep_study(car, speeds, np.asarray(p["fig20_gd_m3"]), out=d, **sweep_kw), out / "fig20_21")
    w20 = studies.write_sweep_outputs(s20, out / "fig20_21")
    s22 = _study(lambda d: studies.sweep_study(car, speeds, np.asarray(p["fig22_gd_m3"]), out=d, **sweep_kw), out / "fig22")
    w22 = studies.write_sweep_outputs(s22, out / "fig22")

    rows = res.summary()
    header = ["speed_kmh", "report_gd_m3", "report_gd_iso_m3", "report_class", "gd_cutoff_mean_m3", "gd_cutoff_std_m3",
              "gd_cutoff_p50_m3", "iso_class", "binding", "report_power_front_W", "power_front_W", "power_front_sem_W",
              "report_power_rear_W", "power_rear_W", "power_rear_sem_W", "power_rms_front_W", "power_rms_rear_W", "n_seeds"]
    table = []
    for r in rows:
        rep = r.get("report") or {}
        table.append([round(r["speed_kmh"], 9), rep.get("gd_max_m3"), rep.get("gd_max_iso_m3"), rep.get("iso_class"),
                      r["gd_cutoff_mean_m3"], r["gd_cutoff_std_m3"], r["gd_cutoff_p50_m3"], r["iso_class"], r["binding"],
                      rep.get("power_front_W"), r["power_front_W"], r["power_front_sem_W"], rep.get("power_rear_W"),
                      r["power_rear_W"], r["power_rear_sem_W"], r["power_rms_front_W"], r["power_rms_rear_W"],
                      r["n_converged"]])
    side = _write_table(out, "table10_vs_report", header, table,
                        dict(note="report: one seed, its eq. (13) Gd (report_gd_iso_m3 = x2, ISO 8608); "
                                  f"ours: ISO 8608, {p['seeds']} seeds x {p['duration_s']:g} s, mean F_d v_d"))
    rel = lambda ps: tuple(ctx.rel(x) for x in ps)  # noqa: E731
    t10_files = rel([out / "table10" / "cutoff.png", out / "table10" / "break_probability.png", *side]
                    + [w for w in written if w.suffix != ".png"])
    entries = []
    for r in rows:
        rep = r.get("report")
        if not rep:
            continue
        u = round(r["speed_kmh"], 9)
        g, iso_rep = r["gd_cutoff_mean_m3"], rep["gd_max_m3"] * REPORT_PSD_FACTOR
        spread = r["gd_cutoff_std_m3"] / g if g and math.isfinite(r["gd_cutoff_std_m3"]) else math.nan
        entries.append(Entry(
            f"Table 10, {u:g} km/h: cut-off Gd(n0), mean ± std over seeds", f"{1e6 * rep['gd_max_m3']:.0f} ({rep['iso_class']})",
            f"{1e6 * g:.1f} ± {1e6 * r['gd_cutoff_std_m3']:.1f} ({r['iso_class']})",
            f"ours {g / rep['gd_max_m3']:.2f} x its printed Gd, {g / iso_rep:.2f} x its road's ISO Gd (eq. 13: x2); "
            f"one seed: ±{100 * spread:.0f} % per seed; " + (
                "its run length is unknown (10-s runs raise ours x1.37)" if p["duration_s"] >= 100 else
                f"our {p['duration_s']:g}-s runs raise the cut-off (x1.37 at 10 s vs 100 s)"),
            "1e-6 m^3", files=t10_files))
        entries.append(Entry(
            f"Table 10, {u:g} km/h: power per front / rear damper at the cut-off",
            f"{rep['power_front_W']:.2f} / {rep['power_rear_W']:.2f}",
            f"{format_pm(r['power_front_W'], r['power_front_sem_W'])} / {format_pm(r['power_rear_W'], r['power_rear_sem_W'])}",
            "ours at our lower cut-off (row above; power ∝ Gd); if its 'average (RMS)' is an RMS power: "
            f"RMS/mean = {r['power_rms_front_W'] / r['power_front_W']:.2f} here", "W", files=t10_files))
    pf = np.array([r["power_front_W"] for r in rows])
    pr = np.array([r["power_rear_W"] for r in rows])
    rep_rows = [r["report"] for r in rows if r.get("report")]
    frac = [r["binding_fraction"].get("xi", math.nan) for r in rows]
    entries.append(Entry("largest mean power per front / rear damper (Table 10, mean over speeds)",
                         f"{np.mean([r['power_front_W'] for r in rep_rows]):.2f} / {np.mean([r['power_rear_W'] for r in rep_rows]):.2f}",
                         f"{np.nanmean(pf):.2f} / {np.nanmean(pr):.2f}",
                         "lower cut-off roughness (PSD convention x2, run length, short waves) and mean vs RMS power",
                         "W", files=t10_files))
    lo_f, hi_f = 100 * np.nanmin(frac), 100 * np.nanmax(frac)
    entries.append(Entry("binding constraint at the cut-off", "xi, always",
                         f"xi in {lo_f:.0f} % of seeds at every speed" if round(lo_f) == round(hi_f) else
                         f"xi in {lo_f:.0f}-{hi_f:.0f} % of seeds", "", files=t10_files))
    # Figs. 20-21: power against roughness
    (f20, _), (r20, _) = s20.axle_stats()
    pb20 = s20.break_probability()[0]
    slopes = _loglog_slopes(s20.gd_m3, f20, pb20)
    law = studies.quarter_car_power(s20.speeds_m_s[:, None], s20.gd_m3[None, :], float(car.tyre_rate_front))
    ok = pb20 < 0.5
    law_ratio = (f20 / law)[ok]
    fig20_files = rel([out / "fig20_21" / "power_front_vs_roughness.png", out / "fig20_21" / "power_rear_vs_roughness.png",
                       out / "fig20_21" / "break_probability.png"] + [w for w in w20 if w.suffix != ".png"])
    sweep_note = f"{p['sweep_seeds']} seeds x {p['duration_s']:g} s"
    entries.append(Entry("Figs. 20-21: slope of log(front power) against log Gd, per speed", "1 (linear in Gd)",
                         f"{np.nanmin(slopes):.3f} - {np.nanmax(slopes):.3f}", f"({sweep_note})",
                         files=fig20_files))
    entries.append(Entry("Figs. 20-21: front power / quarter-car law pi^2 n0^2 Gd u k_t (unbroken grid points)",
                         None, f"{np.min(law_ratio):.3f} - {np.max(law_ratio):.3f}" if law_ratio.size else "n/a",
                         "not in the report (Zuo & Zhang's law, its section 6); the body couples the axles", files=fig20_files))
    # Fig. 22: power against speed
    fits = s22.speed_fits()
    fig22_files = rel([out / "fig22" / "power_vs_speed.png"] + [w for w in w22 if w.suffix != ".png"])
    r2 = np.concatenate([fits["front"][1], fits["rear"][1]])
    entries.append(Entry("Fig. 22: fit P = k u through the origin, R^2 (front and rear, 4 roughnesses)", "proportional to u",
                         f"{np.nanmin(r2):.4f} - {np.nanmax(r2):.4f}", f"({sweep_note})", files=fig22_files))
    k16 = [fits["front"][0][j] for j, g in enumerate(s22.gd_m3) if abs(g - 16e-6) < 1e-12]
    if k16:
        entries.append(Entry("Fig. 22: front slope k at Gd = 16e-6 m^3 (class A)", None, float(k16[0]),
                             "the report plots it without a number; quarter-car law: "
                             f"{float(studies.quarter_car_power(1.0, 16e-6, float(car.tyre_rate_front))):.3g} W/(m/s)",
                             "W/(m/s)", files=fig22_files))
    return entries


# --------------------------------------------------------------------------------------
# stage: calibration (section 8.3)

CAL_SPEED_KMH = 55.44
CAL_TARGET_M_S = 0.0301
REPORT_CAL_GD_M3 = 6.4e-6
REPORT_CAL_POWER_W = 8.3


CAL_TOL = 1e-4


def _cal_params(ctx: Context) -> dict:
    return dict(vehicle=ctx.vehicle_signature(), speed_kmh=CAL_SPEED_KMH, target_m_s=CAL_TARGET_M_S,
                seeds=max(2, ctx.n_seeds(64, 8)), duration_s=10.0 if ctx.quick else 100.0, corners=[0, 1],
                method="ehsa_jax.calibrate (Newton on ln Gd, AD slope)", tol=CAL_TOL)


def _cal_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from ..analysis import calibrate
    from ..road import REPORT_PSD_FACTOR, classify
    from .._simulate import simulate

    p = _cal_params(ctx)
    result = calibrate(ctx.vehicle, p["speed_kmh"] / 3.6, p["target_m_s"], metric="damper_velocity_rms_m_s",
                       point="front", seeds=p["seeds"], duration=p["duration_s"], tol=p["tol"])
    cal = result.to_json()
    # the same seeds at the calibrated roughness, per seed (figure, RMS power)
    res = simulate(ctx.vehicle, p["speed_kmh"] / 3.6, result.gd_m3, seeds=p["seeds"], duration=p["duration_s"])
    ok = ~np.asarray(res.failed)
    idx = list(p["corners"])
    per_seed = {k: np.mean(np.asarray(res.metrics[k])[:, idx], axis=1)[ok]
                for k in ("damper_velocity_rms_m_s", "power_mean_W", "power_rms_W")}
    stat = {k: (float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0)
            for k, v in per_seed.items()}
    awz = np.asarray(res.metrics["awz_m_s2"])[:, 0][ok]
    out = ctx.folder
    summary = dict(cal, seeds=p["seeds"], duration_s=p["duration_s"], speed_kmh=p["speed_kmh"],
                   front_damper_velocity_rms_m_s=stat["damper_velocity_rms_m_s"], front_power_mean_W=stat["power_mean_W"],
                   front_power_rms_W=stat["power_rms_W"], awz_cog_m_s2=float(np.mean(awz)),
                   report=dict(gd_m3=REPORT_CAL_GD_M3, gd_iso_m3=REPORT_CAL_GD_M3 * REPORT_PSD_FACTOR,
                               power_rms_front_W=REPORT_CAL_POWER_W))
    js = _write_json(out / "calibration.json", summary)
    seeds = np.asarray(res.seeds)[ok] if np.ndim(res.seeds) else np.arange(ok.sum())
    csv_path = _write_csv(out / "calibration_seeds.csv", ["seed", "front_damper_velocity_rms_m_s", "front_power_mean_W",
                                                          "front_power_rms_W", "awz_cog_m_s2"],
                          [[int(s), float(a), float(b), float(c), float(d)] for s, a, b, c, d in
                           zip(seeds, per_seed["damper_velocity_rms_m_s"], per_seed["power_mean_W"], per_seed["power_rms_W"], awz)])
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 4.2), constrained_layout=True)
    k = np.arange(seeds.size)
    a1.plot(k, per_seed["damper_velocity_rms_m_s"], "o", ms=4, label="simulated, per seed")
    a1.axhline(p["target_m_s"], color="k", ls="--", label=f"logged {p['target_m_s']:g} m/s (target)")
    a1.axhline(stat["damper_velocity_rms_m_s"][0], color="C0", lw=1, label="mean over seeds")
    a1.set_xlabel("road seed")
    a1.set_ylabel("RMS front damper velocity (m/s)")
    a1.set_title(f"Gd(n0) = {cal['gd_m3']:.3g} m$^3$ at {p['speed_kmh']:g} km/h")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(k, per_seed["power_mean_W"], "o", ms=4, label="mean power F v")
    a2.plot(k, per_seed["power_rms_W"], "s", ms=4, label="RMS power sqrt(mean (F v)^2)")
    a2.axhline(REPORT_CAL_POWER_W, color="k", ls="--", label=f"report {REPORT_CAL_POWER_W:g} W (RMS)")
    a2.set_xlabel("road seed")
    a2.set_ylabel("power per front damper (W)")
    a2.set_ylim(bottom=0)
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    fig_path = _save(fig, out / "calibration.png")
    files = tuple(ctx.rel(x) for x in (fig_path, js, csv_path))
    gd, gd_sem = cal["gd_m3"], cal["gd_sem_m3"]
    run = f"{p['seeds']} seeds x {p['duration_s']:g} s"
    return [
        Entry(f"roughness Gd(n0) for RMS front damper velocity {p['target_m_s']:g} m/s at {p['speed_kmh']:g} km/h",
              REPORT_CAL_GD_M3, gd,
              f"its Gd is in its eq. (13) convention (= {REPORT_CAL_GD_M3 * REPORT_PSD_FACTOR:.3g} m^3 ISO, x2); "
              f"ours is ISO; {run}", "m^3", gd_sem, files),
        Entry("ISO 8608 class", "A", classify(gd), "", files=files),
        Entry("simulated RMS front damper velocity there (target: the logged value)", p["target_m_s"],
              result.simulated, f"Newton on ln Gd with the AD slope (d ln v / d ln Gd = {result.elasticity:.3f}), "
              f"{result.iterations} iterations, to {100 * p['tol']:g} % on {run}", "m/s", result.simulated_sem, files),
        Entry("RMS power per front damper sqrt(mean (F v)^2)", REPORT_CAL_POWER_W, stat["power_rms_W"][0],
              "the report's 8.3 W is the logged RMS power its simulation matched; ours is simulated at our Gd",
              "W", stat["power_rms_W"][1], files),
        Entry("mean (harvestable) power per front damper mean(F v)", None, stat["power_mean_W"][0],
              "the report quotes only the RMS power; mean = RMS / "
              f"{stat['power_rms_W'][0] / stat['power_mean_W'][0]:.2f} here", "W", stat["power_mean_W"][1], files),
    ]


# --------------------------------------------------------------------------------------
# stage: sensitivity (section 7.2, Figs. 23-27)

SENS_SPEED_KMH = 60.0
SENS_GD_M3 = 64e-6  # ISO 8608 class B, geometric mean
SENS_MODE = "forward"  # 19 tangents: faster than 7 reverse passes here (benchmarks/RESULTS.md)


def _sens_cars(ctx: Context) -> dict:
    """The vehicle with each damper kind the sweeps use (REPORT_SWEEPS: table; Fig. 27 linear)."""
    from .._quotes import REPORT_SWEEPS

    return {d: _load_vehicle(ctx.vehicle_spec, damper=d) for d in dict.fromkeys(s["damper"] for s in REPORT_SWEEPS.values())}


def _sens_params(ctx: Context) -> dict:
    from ..cli._design import _stable_dt
    from .._quotes import REPORT_QUOTES, REPORT_SWEEPS
    from ..studies import vehicle_signature

    cars = _sens_cars(ctx)
    duration = 5.0 if ctx.quick else 50.0
    return dict(
        vehicles={d: dict(spec=ctx.vehicle_spec, **vehicle_signature(c)) for d, c in cars.items()},
        speed_kmh=SENS_SPEED_KMH, gd_m3=SENS_GD_M3, seeds=max(2, ctx.n_seeds(64, 4)), duration_s=duration,
        sweep_seeds=max(2, ctx.n_seeds(16, 4)), sweep_duration_s=duration, warmup_s=2.0, mode=SENS_MODE,
        dt_s=_stable_dt(cars, list(REPORT_SWEEPS), 1e-3, duration, "iso2631"),
        sweeps={k: dict(v, factors=list(v["factors"])) for k, v in REPORT_SWEEPS.items()},
        quotes=[list(q) for q in REPORT_QUOTES],
    )


def _sens_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from ..analysis import _sensitivity as gradients
    from ..plots import _plots as plots
    from ..cli._design import SWEEP_TITLES, quote_rows, report_sweeps, write_sweeps
    from ..road import classify

    p = _sens_params(ctx)
    cars = _sens_cars(ctx)
    out = ctx.folder
    speed, gd = p["speed_kmh"] / 3.6, p["gd_m3"]
    kw = dict(dt=p["dt_s"], warmup=p["warmup_s"], wk="iso2631", dtype="float32")
    # one elasticity table of the table-damper car: every parameter, speed and Gd (the step
    # of the sweeps, so that with equal seeds it also gives their tangents)
    sens = gradients.sensitivity(cars["table"], speed, gd, seeds=p["seeds"], duration=p["duration_s"], mode=p["mode"], **kw)
    doc = sens.to_json()
    js = _write_json(out / "sensitivity.json", doc)
    rows = sens.rows()
    csv_path = _write_csv(out / "sensitivity.csv", list(rows[0]), [list(r.values()) for r in rows])
    png = Path(plots.plot_sensitivity(sens, out / "sensitivity.png"))
    log = (lambda m: ctx.log(f"  sensitivity: {m}")) if ctx.progress else None
    results, step = report_sweeps(cars, speed, gd, seeds=p["sweep_seeds"], duration=p["sweep_duration_s"],
                                  reuse={"table": sens}, log=log, **kw)
    quotes = quote_rows(results)
    written = write_sweeps(results, quotes, out, speed=speed, gd=gd, dt=step, rel=lambda q: Path(q).name)
    md = next(w for w in written if w.name == "sweeps.md")
    sweeps_js = next(w for w in written if w.name == "sweeps.json")
    sens_files = tuple(ctx.rel(x) for x in (png, js, csv_path))
    run = (f"{p['sweep_seeds']} seeds x {p['sweep_duration_s']:g} s at {p['speed_kmh']:g} km/h, "
           f"class {classify(gd)}")
    entries = []
    for q in quotes:
        fig = q["figure"]
        files = (ctx.rel(out / f"{fig}.png"), ctx.rel(out / f"{fig}.json"), ctx.rel(md), ctx.rel(sweeps_js))
        entries.append(Entry(
            f"{SWEEP_TITLES[fig]} ({q['parameter']} x {q['factor']:g}): {q['metric']} [{q['point']}] / nominal",
            q["report"], q["ours"], f"AD tangent {q['tangent']:.3f}" + (f"; {q['why']}" if q["why"] else ""), "",
            q["ours_sem"], files))

    def el(metric, point, parameter):
        return sens.of(metric, point, parameter)

    note = f"({p['seeds']} seeds x {p['duration_s']:g} s, AD {p['mode']} mode)"
    e, s = el("power_mean_W", "front", "tyre_rate_front")
    entries.append(Entry("elasticity d ln P[front] / d ln k_t,front (tyre stiffness)", 1.0, e,
                         "quarter-car law P ∝ k_t (eq. 22); the body couples the axles " + note if abs(e - 1) > 2 * s + 0.02
                         else note, "", s, sens_files))
    e, s = el("power_mean_W", "front", "gd")
    entries.append(Entry("elasticity d ln P[front] / d ln Gd (roughness)", 1.0, e,
                         "P ∝ Gd for a linear car (Figs. 20-21); the table dampers are nonlinear " + note
                         if abs(e - 1) > 2 * s + 0.02 else note, "", s, sens_files))
    e, s = el("power_mean_W", "front", "speed")
    entries.append(Entry("elasticity d ln P[front] / d ln u (speed)", 1.0, e,
                         "P ∝ u (Fig. 22) holds for the seed mean; per seed a longer road per second adds scatter " + note
                         if abs(e - 1) > 2 * s + 0.02 else note, "", s, sens_files))
    e, s = el("power_mean_W", "front", "damper_front.force_values")
    entries.append(Entry("elasticity d ln P[front] / d ln (front damper force scale)", "≈ 0 (insensitive, Fig. 27)", e,
                         "quarter-car law: P independent of the damping " + note, "", s, sens_files))
    e, s = el("awz_m_s2", "CoG", "body_mass")
    entries.append(Entry("elasticity d ln a_wz[CoG] / d ln m_body", "-1 (a ∝ 1/m, section 7.2)", e,
                         "" if abs(e + 1) <= 2 * s + 0.05 else "the body's suspension frequency moves with the mass " + note,
                         "", s, sens_files))
    row = np.abs(sens.elasticity[sens.index("power_mean_W", "front")])
    vehicle_only = [j for j, p in enumerate(sens.parameters) if p not in ("speed", "gd")]
    j = max(vehicle_only, key=lambda k: row[k])
    name = sens.parameters[j]
    entries.append(Entry("vehicle parameter with the largest |elasticity| of P[front]", "tyre stiffness (section 9)",
                         f"{name} ({sens.elasticity[sens.index('power_mean_W', 'front'), j]:+.2f})",
                         "" if "tyre_rate" in name else "see the elasticity table", files=sens_files))
    if log:
        log(f"dt {step:g} s, sweeps on {run}")
    return entries


# --------------------------------------------------------------------------------------
# stage: design (EHSA generator load)

DESIGN_AWZ_LIMIT = 1.6
REPORT_HARVEST_W = "18-20 (30 % of ~62 W)"


def _design_car(ctx: Context):
    return _load_vehicle(ctx.vehicle_spec, damper="ehsa")


def _design_params(ctx: Context) -> dict:
    from ..analysis import XI_RMS_MAX
    from ..studies import vehicle_signature

    q = ctx.quick
    return dict(vehicle=dict(spec=ctx.vehicle_spec, **vehicle_signature(_design_car(ctx))), speed_kmh=SENS_SPEED_KMH,
                gd_m3=SENS_GD_M3, awz_limit_m_s2=DESIGN_AWZ_LIMIT, xi_rms_max=XI_RMS_MAX, seeds=max(2, ctx.n_seeds(16, 4)),
                duration_s=5.0 if q else 30.0, n_scan=6 if q else 12, resistance_range_ohm=[0.05, 20.0],
                variables=["external_resistance"], barrier=[1e-2, 1e-3] if q else [1e-2, 1e-3, 1e-4],
                max_steps=30 if q else 60, dtype="float32" if q else "float64")


def _design_run(ctx: Context) -> list[Entry]:
    from ..plots import _plots as plots
    from ..analysis import optimise_ehsa
    from ..road import classify

    p = _design_params(ctx)
    car = _design_car(ctx)
    res = optimise_ehsa(car, p["speed_kmh"] / 3.6, p["gd_m3"], variables=tuple(p["variables"]),
                        resistance_range=tuple(p["resistance_range_ohm"]), awz_limit=p["awz_limit_m_s2"],
                        xi_rms_max=p["xi_rms_max"], seeds=p["seeds"], duration=p["duration_s"], n_scan=p["n_scan"],
                        barrier=tuple(p["barrier"]), max_steps=p["max_steps"], dtype=p["dtype"], batch_size=p["seeds"])
    out = ctx.folder
    js = _write_json(out / "design.json", res.to_json())
    png = Path(plots.plot_design(res, out / "design.png"))
    sc = res.scan
    csv_path = _write_csv(out / "design_scan.csv", list(sc), [list(r) for r in zip(*sc.values())])
    files = tuple(ctx.rel(x) for x in (png, js, csv_path))
    run = f"{p['seeds']} seeds x {p['duration_s']:g} s at {p['speed_kmh']:g} km/h, class {classify(p['gd_m3'])}"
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


# --------------------------------------------------------------------------------------
# the registry (append stages here or from outside: STAGES.append(Stage(...)))

STAGES: list[Stage] = [
    Stage("static", "Fig. 12: static check, corner loads and deflections", _static_run, _static_args),
    Stage("road", "Figs. 14 and 19: ISO 8608 road profile and its spatial PSD", _road_run, _road_params),
    Stage("wk", "Fig. 18: Wk weighting filters against ISO 2631-1", _wk_run, _wk_args),
    Stage("cutoff", "Table 10 and Figs. 20-22: cut-off roughness, power against roughness and speed", _cutoff_run,
          _cutoff_params),
    Stage("calibration", "Section 8.3: roughness calibrated to the logged damper velocity", _cal_run, _cal_params,
          version=2),
    Stage("sensitivity", "Figs. 23-27: parameter sensitivity by one-at-a-time sweeps and by AD gradients", _sens_run,
          _sens_params, version=2),
    Stage("design", "EHSA design: the generator load for the most electrical power within the ride limits", _design_run,
          _design_params),
]


# --------------------------------------------------------------------------------------
# command line


def add_parser(subparsers) -> None:
    """Add the ``reproduce`` subcommand to the ``ehsa-jax`` subparsers (imports nothing heavy)."""
    stages = "; ".join(f"{s.name} = {s.title}" for s in STAGES)
    p = subparsers.add_parser(
        "reproduce", help="reproduce the report's simulation study: figures, tables and report.md in one folder",
        description="Run the report's simulation study stage by stage (" + stages + "). Each stage writes "
        "PNG figures and CSV + JSON tables into DIR/<stage>/; DIR/report.md puts the report's values beside ours "
        "with the reason for each difference (DIR/report.json: the same, machine readable). A re-run with the "
        "same arguments reuses the finished stages. The full study takes about 5 minutes on 2 CPU cores "
        "(more with the sensitivity and design stages); --quick 1-3 minutes (less with the compilation cache).",
    )
    p.add_argument("--out", metavar="DIR", required=True, help="output folder (created; finished stages in it are reused)")
    p.add_argument("--quick", action="store_true",
                   help="few seeds and 5-10-s runs: checks the pipeline in 1-3 minutes (the numbers are rough)")
    p.add_argument("--vehicle", metavar="NAME|FILE.toml", default="sunswift-vii",
                   help=f"vehicle preset ({', '.join(PRESET_VEHICLES)}) or TOML file, with its default dampers "
                   "(default sunswift-vii: Table 1, Table 6 dampers)")
    p.add_argument("--seeds", metavar="N", type=_count, default=None,
                   help="road seeds of every Monte Carlo stage (default: cut-off 256, sweeps 64, calibration 64, "
                   "road profiles 16, sensitivity 64 (its Figs. 23-27 sweeps 16), design 16; --quick: 4, 4, 8, 4, 4 (4), 4; "
                   f"road profiles at most {ROAD_MAX_SEEDS}; at least 2 for calibration, sensitivity and design)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars inside the long stages")
    p.set_defaults(func=cmd_reproduce)


def cmd_reproduce(args) -> int:
    from ..cli._studies import _check_out  # one --out check for every study command

    out = _check_out(args.out)
    car = _load_vehicle(args.vehicle)
    _enable_compilation_cache()
    out.mkdir(exist_ok=True)
    ctx = Context(out=out, quick=args.quick, vehicle_spec=args.vehicle, vehicle=car, seeds=args.seeds,
                  progress=not args.no_progress)
    t0 = time.perf_counter()
    records = run_stages(ctx)
    cmd = "ehsa-jax reproduce --out " + str(args.out) + (" --quick" if args.quick else "") + \
        (f" --vehicle {args.vehicle}" if args.vehicle != "sunswift-vii" else "") + \
        (f" --seeds {args.seeds}" if args.seeds is not None else "")
    md, _ = write_report(ctx, records, cmd)
    ctx.log(f"reproduce: {len(records)} stages in {time.perf_counter() - t0:.1f} s "
            f"({sum(r['reused'] for r in records)} reused)")
    print(md)
    return 0
