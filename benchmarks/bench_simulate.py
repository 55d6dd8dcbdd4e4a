#!/usr/bin/env python
"""Benchmark of ``ehsa_jax.simulate`` against baselines measured in the same run.

    python benchmarks/bench_simulate.py [--quick] [--no-write]

Cases (Sunswift VII full car, table dampers, float32, 60 km/h, Gd = 64e-6 m^3, Wk iso2631,
dt = 1 ms, the simulator's default chunk and batch_size):

1. ``simulate``: the library (compile time reported separately: first call - second call).
2. Baseline A: the same computation as a hand-written ``lax.scan`` RK4 loop (the library's
   vector field, Wk step map, monitor and road generator; no diffrax, no ``MonitoredRK4``).
3. Baseline B: the same equations as one coupled ODE (ride model + continuous Wk filters)
   with ``diffrax.Tsit5()`` at a constant step in ``diffeqsolve`` (SaveAt(t1=True), no
   metrics): the cost of the built-in solvers.
4. Baseline C: SciPy ``solve_ivp`` (RK45) of an independent float64 NumPy implementation of
   the same equations, one seed, a short stretch of road, extrapolated.
5. Peak RSS (and compile time) of ``simulate`` with 1024 seeds x 100 s in a subprocess.
6. Time per realisation against ``batch_size`` (simulate and baseline A).
7. Diagnostics: the road generator alone, the fixed cost of a simulate call, baseline A with
   its batches on a thread pool (one batch per core), recompilation on a new duration.

Every time is reported as "ms per 100-s realisation": wall time / columns, scaled by
steps where a case runs fewer steps than ``simulate(duration=100)`` does (100 s measured plus
the default 2 s warm-up = 102 000 RK4 steps). The table and the machine info are printed and
written into ``benchmarks/RESULTS.md`` between ``<!-- bench_simulate -->`` markers.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import ehsa_jax
from ehsa_jax.comfort import wk_discrete, wk_filter
from ehsa_jax.road import Road, history_length, seed_keys
from ehsa_jax.solve import GridInput, StepArgs
from ehsa_jax.vehicle import RideState, corner_model, equilibrium
import ehsa_jax._simulate as sim  # its internals: the step function and monitor timed against bare loops
from _machine import machine_info  # noqa: E402  (benchmarks/_machine.py)
from _results import RESULTS, write_results  # noqa: E402  (benchmarks/_results.py)

SPEED = 60.0 / 3.6  # 16.667 m/s
GD = 64e-6
WK = "iso2631"
DT = 1e-3
DTYPE = jnp.float32
DEFAULTS = ehsa_jax.RunSpec()  # simulate's defaults are the run specification's
BATCH = DEFAULTS.batch_size
CHUNK = DEFAULTS.chunk_steps
WARMUP = DEFAULTS.warmup
STEPS_PER_REAL = int(round((100.0 + WARMUP) / DT))  # RK4 steps of one simulate(duration=100) column


def log(*a):
    print(*a, flush=True)


# --------------------------------------------------------------------------------------
# machine info


def load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


# --------------------------------------------------------------------------------------
# the batches simulate() builds (scalar speed/gd, one vehicle, point contact)
#
# The baselines reuse the library's physics (vector field, Wk filters, monitor, road generator) but keep
# their own run configuration, so that they survive changes of the private ``Settings``.


class RunCfg(eqx.Module):
    """Static configuration of one baseline run."""

    dt: float = eqx.field(static=True)
    chunk: int = eqx.field(static=True)
    n_chunks: int = eqx.field(static=True)  # all chunks, warm-up included
    warm_steps: int = eqx.field(static=True)  # steps before the measured window
    history: int = eqx.field(static=True)
    contact_loss: bool = eqx.field(static=True, default=False)

    @property
    def n_steps(self) -> int:  # measured steps
        return self.n_chunks * self.chunk - self.warm_steps


def batches(car, n_seeds: int, duration: float, batch_size: int = BATCH, chunk: int = CHUNK, warmup: float = WARMUP,
            dtype=DTYPE, seeds=None):
    """(RunCfg, [(model, road, column ids), ...]) laid out as ``simulate`` lays out its batches."""
    ids = np.arange(n_seeds) if seeds is None else np.asarray(seeds)
    n_steps, warm = int(round(duration / DT)), int(round(warmup / DT))
    chunk_eff = min(chunk, n_steps + warm)
    if (n_steps + warm) % chunk_eff or warm % chunk_eff:
        raise ValueError("the baselines need warm-up and duration in whole chunks")
    wheelbase = float(car.wheelbase)
    rc = RunCfg(dt=DT, chunk=chunk_eff, n_chunks=(n_steps + warm) // chunk_eff, warm_steps=warm,
                history=history_length(wheelbase / SPEED, DT, 0))
    width = min(batch_size, n_seeds)
    out = []
    for start in range(0, n_seeds, width):
        sl = np.arange(start, start + width).clip(max=n_seeds - 1)  # pad the last batch, like simulate
        model = corner_model(car, dtype)
        road = Road(
            speed=jnp.full((width,), SPEED, dtype),
            gd=jnp.full((width,), GD, dtype),
            cutoff=jnp.asarray(ehsa_jax.road.DEFAULT_CUTOFF, dtype),
            delay=jnp.full((width,), wheelbase / SPEED, dtype),
            contact_length=jnp.zeros((width,), dtype),
            keys=seed_keys(ids[sl]),
            envelope_steps_max=0,
        )
        out.append((model, road, sl))
    return rc, out


def _start(model, wk, road, rc: RunCfg):
    """Initial (ride, Wk states) and road state, as ``simulate.run_columns`` starts them."""
    return sim.initial_state(model, wk, road, rc.history, rc.dt)


def _road_chunk(model, road, rs, k0, length, dt):
    """Road heights (nc, length+1, n) of one chunk, exactly as ``_chunk`` draws them."""
    rs, front, rear = road.advance(rs, k0, length, dt)
    zg = jnp.stack([(rear if r else front)[tr] for tr, r in zip(model.tracks, model.rear)])
    return rs, zg


class Stats(eqx.Module):
    acc: dict
    finite: Array


# --------------------------------------------------------------------------------------
# Baseline A: hand-written lax.scan RK4 with the same monitor statistics


@eqx.filter_jit
def scan_run(model, wk, road, rc: RunCfg):
    """Same statistics as ``simulate.run_columns``: outer scan over chunks, inner scan over RK4
    steps. Per step: the four RK4 stages of the ride model (``simulate._make_evaluate``), the Wk
    states stepped by ``wk.step`` (a ``DiscreteWk``, scheme "rk4") with the stages' body
    accelerations, then ``simulate._monitor`` on the step-end values (evaluate at (t1, ride1))."""
    dtype = model.tyre_rate.dtype
    n = road.keys.shape[-1]
    (ride, x), rs = _start(model, wk, road, rc)
    evaluate = sim._make_evaluate(rc.dt, rc.contact_loss)
    args_shape = StepArgs(model, wk, GridInput(jnp.zeros((model.n_corners, rc.chunk + 1, n), dtype)), jnp.zeros((), dtype))
    ex = jax.eval_shape(lambda: sim._monitor(0.0, ride, x, evaluate(0.0, ride, args_shape)[1], args_shape))
    full = lambda tree, v: jax.tree.map(lambda s: jnp.full(s.shape, v, s.dtype), tree)  # noqa: E731
    empty = dict(sum=full(ex["sum"], 0.0), max=full(ex["max"], -jnp.inf), min=full(ex["min"], jnp.inf),
                 first=jax.tree.map(lambda s: jnp.full(s.shape, jnp.inf, dtype), ex["first"]))
    axpy = lambda a, x, b: jax.tree.map(lambda u, v: u + a * v, x, b)  # noqa: E731

    def chunk(carry, i):
        (ride, x), rs, stats, finite = carry
        k0 = i * rc.chunk
        rs, zg = _road_chunk(model, road, rs, k0, rc.chunk, rc.dt)
        start = (rc.warm_steps - k0).astype(dtype)
        args = StepArgs(model, wk, GridInput(zg), start)
        t_start = jnp.zeros((), dtype)
        g0 = sim._monitor(t_start, ride, x, evaluate(t_start, ride, args)[1], args)["sum"]

        def step(c, j):
            ride, x, g, acc = c
            t0 = j.astype(dtype)
            t1 = t0 + 1.0
            k1, a1 = evaluate(t0, ride, args)
            k2, a2 = evaluate(t0 + 0.5, axpy(0.5, ride, k1), args)
            k3, a3 = evaluate(t0 + 0.5, axpy(0.5, ride, k2), args)
            k4, a4 = evaluate(t1, axpy(1.0, ride, k3), args)
            ride1 = jax.tree.map(lambda y, a, b, c, d: y + (1.0 / 6.0) * (a + 2.0 * (b + c) + d), ride, k1, k2, k3, k4)
            x1 = wk.step(x, a1["u"], a2["u"], a3["u"], a4["u"])
            out = sim._monitor(t1, ride1, x1, evaluate(t1, ride1, args)[1], args)
            acc = dict(
                sum=jax.tree.map(lambda a, u, v: a + 0.5 * (u + v), acc["sum"], g, out["sum"]),
                max=jax.tree.map(jnp.maximum, acc["max"], out["max"]),
                min=jax.tree.map(jnp.minimum, acc["min"], out["min"]),
                first=jax.tree.map(lambda a, b: jnp.where(b & jnp.isinf(a), t1, a), acc["first"], out["first"]),
            )
            return (ride1, x1, out["sum"], acc), None

        (ride1, x1, _, acc), _ = jax.lax.scan(step, (ride, x, g0, empty), jnp.arange(rc.chunk))
        y1 = (ride1, x1)
        ok = jnp.all(jnp.stack([jnp.all(jnp.isfinite(v.reshape(-1, n)), axis=0) for v in jax.tree.leaves(y1)]), axis=0)
        off = (k0 - rc.warm_steps).astype(dtype)
        stats = dict(  # the monitor masks the warm-up itself (t < start)
            sum=jax.tree.map(jnp.add, stats["sum"], acc["sum"]),
            max=jax.tree.map(jnp.maximum, stats["max"], acc["max"]),
            min=jax.tree.map(jnp.minimum, stats["min"], acc["min"]),
            first=jax.tree.map(lambda a, b: jnp.minimum(a, b + off), stats["first"], acc["first"]),
        )
        return (y1, rs, stats, finite & ok), None

    carry0 = ((ride, x), rs, empty, jnp.ones((n,), bool))
    (_, _, stats, finite), _ = jax.lax.scan(chunk, carry0, jnp.arange(rc.n_chunks))
    return Stats(stats, finite)


def default_workers(n_seeds: int, batch_size: int = BATCH) -> int:
    """Threads simulate uses by default for n_seeds columns."""
    n_dev = len(jax.devices())
    n_batches = -(-n_seeds // min(batch_size * n_dev, n_seeds))
    return min(max(1, (os.cpu_count() or 1) // n_dev), n_batches)


def run_scan(car, n_seeds, duration, batch_size=BATCH, threads: int = 1):
    """Baseline A over all batches, one batch at a time (threads=1) or spread over a pool of
    threads as simulate does with its ``workers`` (XLA:CPU runs one batch on one core and a JAX
    call releases the GIL, so the threads run batches on several cores at once).

    Returns (stats per batch as numpy, RunCfg).
    """
    rc, bs = batches(car, n_seeds, duration, batch_size)
    wkd = wk_discrete(WK, DT, DTYPE, "rk4")  # what simulate steps its Wk filters with
    one = lambda mrs: jax.tree.map(np.asarray, scan_run(mrs[0], wkd, mrs[1], rc))  # noqa: E731
    if threads > 1:
        with ThreadPoolExecutor(threads) as pool:
            outs = list(pool.map(one, bs))
    else:
        outs = [one(b) for b in bs]
    keep = [min(len(sl), n_seeds - int(sl[0])) for _, _, sl in bs]
    return [jax.tree.map(lambda x, k=k: x[..., :k], st) for st, k in zip(outs, keep)], rc


def scan_metrics(outs, rc: RunCfg) -> dict:
    """A few per-seed metrics (seeds first) of baseline A, to check it against simulate."""
    cat = lambda f: np.concatenate([f(st) for st in outs], axis=-1).T  # noqa: E731
    n = rc.n_steps
    return {
        "awz_m_s2 (CoG)": cat(lambda st: np.sqrt(np.maximum(st.acc["sum"]["aw"][0, 0], 0) / n)[None]),
        "power_mean_W": cat(lambda st: st.acc["sum"]["power"] / n),
        "stroke_rms_m": cat(lambda st: np.sqrt(np.maximum(st.acc["sum"]["stroke_sq"], 0) / n)),
        "stroke_max_m": cat(lambda st: st.acc["max"]["stroke"]),
        "xi_max": cat(lambda st: st.acc["max"]["xi"]),
    }


def compare_metrics(mine: dict, res) -> dict:
    """Max relative difference of each of ``mine`` against the SimResult ``res``."""
    out = {}
    for k, v in mine.items():
        ref = res.metrics["awz_m_s2"][:, :1] if k.startswith("awz_m_s2") else res.metrics[k]
        out[k] = float(np.nanmax(np.abs(v - ref) / np.maximum(np.abs(ref), 1e-12)))
    return out


@eqx.filter_jit
def road_run(model, road, rc: RunCfg):
    """Diagnostic: the road generator alone (``Road.advance`` per chunk, as in ``_chunk``)."""
    rs = road.init(rc.history, rc.dt, model.tyre_rate.dtype)

    def chunk(carry, i):
        rs, acc = carry
        rs, zg = _road_chunk(model, road, rs, i * rc.chunk, rc.chunk, rc.dt)
        return (rs, acc + jnp.sum(zg, axis=1)), None

    (_, acc), _ = jax.lax.scan(chunk, (rs, jnp.zeros((model.n_corners, road.keys.shape[-1]), rs.front.dtype)),
                               jnp.arange(rc.n_chunks))
    return acc


def run_road(car, n_seeds, duration, batch_size=BATCH):
    rc, bs = batches(car, n_seeds, duration, batch_size)
    return [np.asarray(road_run(model, road, rc)) for model, road, _ in bs]


# --------------------------------------------------------------------------------------
# Baseline B: naive diffrax (Tsit5, constant step, no metrics)


@eqx.filter_jit
def tsit5_run(model, wk, road, rc: RunCfg):
    """The coupled continuous ODE of ride model and Wk filters (time in steps): the ride
    derivative of ``simulate._make_evaluate`` and dx/dt = ``wk.filter.derivative(x, aux["u"]) * dt``
    (the continuous filter of the ``DiscreteWk``), integrated by ``diffrax.Tsit5`` with constant
    unit steps. Returns the final (ride, Wk states)."""
    dtype = model.tyre_rate.dtype
    y, rs = _start(model, wk, road, rc)
    evaluate = sim._make_evaluate(rc.dt, rc.contact_loss)

    def vf(t, y, args):
        ride, x = y
        dride, aux = evaluate(t, ride, args)
        return dride, rc.dt * args.wk.filter.derivative(x, aux["u"])

    term = diffrax.ODETerm(vf)

    def chunk(carry, i):
        y, rs = carry
        rs, zg = _road_chunk(model, road, rs, i * rc.chunk, rc.chunk, rc.dt)
        args = StepArgs(model, wk, GridInput(zg), jnp.zeros((), dtype))
        sol = diffrax.diffeqsolve(
            term, diffrax.Tsit5(), t0=0.0, t1=float(rc.chunk), dt0=1.0, y0=y, args=args,
            saveat=diffrax.SaveAt(t1=True), stepsize_controller=diffrax.ConstantStepSize(), max_steps=rc.chunk,
        )
        return (jax.tree.map(lambda x: x[0], sol.ys), rs), None

    (y, _), _ = jax.lax.scan(chunk, (y, rs), jnp.arange(rc.n_chunks))
    return y


def run_tsit5(car, n_seeds, duration, batch_size=BATCH):
    rc, bs = batches(car, n_seeds, duration, batch_size, warmup=0.0)
    wkd = wk_discrete(WK, DT, DTYPE, "rk4")
    out = [np.asarray(tsit5_run(model, wkd, road, rc)[0].joined().q) for model, road, _ in bs]
    return out, rc.n_chunks * rc.chunk


# --------------------------------------------------------------------------------------
# Baseline C: SciPy solve_ivp of an independent NumPy implementation (float64)


class NumpyFullCar:
    """The full-car ride model plus Wk filters of the three body accelerations, float64 NumPy.

    State: [q (7: heave, pitch, roll, 4 wheels), v (7), Wk states (ns x 3)]. Road heights are
    interpolated linearly between the 1-ms grid samples (as the simulator does).
    """

    def __init__(self, car, t_grid, zg_grid):
        with jax.enable_x64(True):
            m = corner_model(car, jnp.float64)
            w = wk_filter(WK, jnp.float64)
            a = lambda x: np.asarray(x, dtype=np.float64)  # noqa: E731
            self.kin = a(m.kinematics)[..., 0]  # (4, 3)
            self.inertia = a(m.body_inertia)[:, 0]  # (3,)
            self.mu = a(m.unsprung_mass)[:, 0]
            self.kw = a(m.wheel_rate)[:, 0]
            self.mr = a(m.motion_ratio)[:, 0]
            self.kt = a(m.tyre_rate)[:, 0]
            self.tables = [(a(d.velocity)[:, 0], a(d.force_values)[:, 0]) for d in m.dampers]
            self.damper_corners = m.damper_corners
            self.A, self.B, self.C = a(w.A), a(w.B), a(w.C)
        self.nb, self.nc, self.ns = 3, 4, self.A.shape[0]
        self.nq = self.nb + self.nc
        self.t0, self.dtg = float(t_grid[0]), float(t_grid[1] - t_grid[0])
        self.zg = np.asarray(zg_grid, dtype=np.float64)  # (m, 4)
        self.nfev = 0

    @staticmethod
    def _table(v, vk, fk):
        """Piecewise-linear table, end segments extended linearly."""
        f = np.interp(v, vk, fk)
        lo, hi = v < vk[0], v > vk[-1]
        if lo.any():
            f = np.where(lo, fk[0] + (fk[1] - fk[0]) / (vk[1] - vk[0]) * (v - vk[0]), f)
        if hi.any():
            f = np.where(hi, fk[-1] + (fk[-1] - fk[-2]) / (vk[-1] - vk[-2]) * (v - vk[-1]), f)
        return f

    def road(self, t):
        s = (t - self.t0) / self.dtg
        i = min(max(int(math.floor(s)), 0), self.zg.shape[0] - 2)
        fr = s - i
        return self.zg[i] + fr * (self.zg[i + 1] - self.zg[i])

    def forces(self, q, v, zg):
        nb = self.nb
        zc, vc = self.kin @ q[:nb], self.kin @ v[:nb]
        zu, vu = q[nb:], v[nb:]
        stroke = (zu - zc) / self.mr
        vd = (vu - vc) / self.mr
        fd = np.concatenate([self._table(vd[lo:hi], *tab) for tab, (lo, hi) in zip(self.tables, self.damper_corners)])
        fc = self.kw * (zu - zc) + fd / self.mr
        ft = self.kt * (zg - zu)
        return stroke, fd, fc, ft

    def rhs(self, t, y):
        self.nfev += 1
        nq = self.nq
        q, v, x = y[:nq], y[nq : 2 * nq], y[2 * nq :].reshape(self.ns, self.nb)
        _, _, fc, ft = self.forces(q, v, self.road(t))
        ab = (self.kin.T @ fc) / self.inertia
        au = (ft - fc) / self.mu
        dx = self.A @ x + self.B[:, None] * ab[None, :]
        return np.concatenate([v, ab, au, dx.ravel()])

    def equilibrium(self, zg):
        """Static position: K q = B zg (springs and tyres only)."""
        nb, nc = self.nb, self.nc
        K = np.zeros((self.nq, self.nq))
        K[:nb, :nb] = np.einsum("ci,c,cj->ij", self.kin, self.kw, self.kin)
        K[:nb, nb:] = -(self.kin * self.kw[:, None]).T
        K[nb:, :nb] = K[:nb, nb:].T
        K[nb:, nb:] = np.diag(self.kw + self.kt)
        rhs = np.concatenate([np.zeros(nb), self.kt * zg])
        return np.linalg.solve(K, rhs)


def scipy_case(car, seed: int, duration: float, check: bool = True):
    """Time solve_ivp(RK45, rtol 1e-6) over ``duration`` s of one seed's road; optional check
    of the stroke history against simulate(record=True, dtype=float64)."""
    wheelbase = float(car.wheelbase)
    with jax.enable_x64(True):
        t, front, rear = ehsa_jax.profile([seed], SPEED, GD, duration, DT, wheelbase=wheelbase)
    model = corner_model(car, jnp.float32)
    zg = np.stack([(rear if r else front)[tr, :, 0] for tr, r in zip(model.tracks, model.rear)], axis=1)  # (m, 4)
    m = NumpyFullCar(car, t, zg)
    # Start from rest in static equilibrium on the heights simulate() uses at step 0: the front
    # profile's last sample for the front wheels, the bridge sample D steps back (the delayed
    # height the rear wheels see) for the rear ones.
    with jax.enable_x64(True):
        rc, ((cm, road, _),) = batches(car, 1, duration, warmup=0.0, dtype=jnp.float64, seeds=[seed])
        rs = road.init(rc.history, DT, jnp.float64)
        d_int = int(np.asarray(road.constants(DT)[3]).reshape(-1)[0])
        h = rs.bridge.shape[1]
        zg0 = np.array([float(rs.bridge[tr, h - 1 - d_int, 0] if r else rs.front[tr, -1, 0])
                        for tr, r in zip(cm.tracks, cm.rear)])
    q0 = m.equilibrium(zg0)
    y0 = np.concatenate([q0, np.zeros(m.nq), np.zeros(m.ns * m.nb)])
    t_eval = t[1:]
    tic = time.perf_counter()
    sol = solve_ivp(m.rhs, (0.0, duration), y0, method="RK45", rtol=1e-6, atol=1e-9, t_eval=t_eval)
    wall = time.perf_counter() - tic
    info = dict(wall_s=wall, nfev=m.nfev, steps=int((m.nfev - 1) // 6), success=bool(sol.success))
    if check:
        r = ehsa_jax.simulate(car, SPEED, GD, seeds=[seed], duration=duration, warmup=0.0, wk=WK,
                              dtype="float64", record=True)
        stroke_sim = r.record["stroke"][0]  # (steps, 4)
        nq = m.nq
        stroke_sp = np.stack([m.forces(sol.y[:nq, k], sol.y[nq : 2 * nq, k], zg[k + 1])[0] for k in range(sol.y.shape[1])])
        x = sol.y[2 * nq :].reshape(m.ns, m.nb, -1)
        aw_sp = m.C @ x[:, 0, :]
        aw_sim = r.record["aw"][0][:, 0]
        rel = lambda a, b: float(np.max(np.abs(a - b)) / np.sqrt(np.mean(b**2)))  # noqa: E731
        info["stroke_maxdiff_rel_rms"] = rel(stroke_sim, stroke_sp)
        info["aw_heave_maxdiff_rel_rms"] = rel(aw_sim, aw_sp)
    return info


# --------------------------------------------------------------------------------------
# peak memory in a subprocess

_CHILD = textwrap.dedent(
    """
    import json, re, sys, time
    def hwm():  # peak RSS of this process image, KiB (unlike ru_maxrss it is reset by exec)
        return int(re.search(r"VmHWM:\\s+(\\d+)", open("/proc/self/status").read()).group(1))
    import ehsa_jax
    car = ehsa_jax.sunswift_vii("table")
    rss0 = hwm()
    kw = dict(seeds=int(sys.argv[1]), duration=float(sys.argv[2]), wk="iso2631")
    t0 = time.perf_counter(); r = ehsa_jax.simulate(car, 60 / 3.6, 64e-6, control_variate=False, **kw); t1 = time.perf_counter()
    rss1 = hwm()
    t2 = None
    if int(sys.argv[3]) > 1:
        r = ehsa_jax.simulate(car, 60 / 3.6, 64e-6, control_variate=False, **kw); t2 = time.perf_counter() - t1
    print(json.dumps(dict(first_s=t1 - t0, second_s=t2, hwm_import_kib=rss0, hwm_first_kib=rss1, hwm_peak_kib=hwm(),
                          n_failed=int(r.failed.sum()), awz_cog=float(r.mean("awz_m_s2")[0]))))
    """
)


def memory_case(n_seeds: int, duration: float, reps: int = 2) -> dict:
    """Run simulate in a fresh interpreter; peak RSS from its VmHWM and, when available, from
    ``/usr/bin/time -v`` (RUSAGE_CHILDREN of this process is useless here: Linux carries the
    parent's RSS high-water mark over fork+exec into the child's ru_maxrss)."""
    cmd = [sys.executable, "-c", _CHILD, str(n_seeds), str(duration), str(reps)]
    gnu_time = Path("/usr/bin/time")
    if gnu_time.exists():
        cmd = [str(gnu_time), "-v"] + cmd
    p = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if p.returncode != 0:
        raise RuntimeError(f"memory subprocess failed ({p.returncode}):\n{p.stderr[-3000:]}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    mt = re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr)
    out["time_v_maxrss_kib"] = int(mt.group(1)) if mt else None
    return out


# --------------------------------------------------------------------------------------
# driver


def timed(fn, reps: int):
    """(first call s, best of ``reps`` further calls s, last result)."""
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return first, min(times), times, out


def per_real_ms(wall_s, n_cols, n_steps):
    """ms per 100-s realisation (STEPS_PER_REAL steps) from a run of n_cols x n_steps."""
    return 1e3 * wall_s / n_cols * STEPS_PER_REAL / n_steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, < 1 min; no 1024-seed memory run")
    ap.add_argument("--no-write", action="store_true", help="do not update benchmarks/RESULTS.md")
    ap.add_argument("--reps", type=int, default=None, help="timed repetitions after the warm-up call (best kept)")
    args = ap.parse_args(argv)
    q = args.quick
    reps = args.reps or (1 if q else 3)
    P = dict(
        main_seeds=32 if q else 256, main_dur=5.0 if q else 100.0,
        b_seeds=32 if q else BATCH, b_dur=2.0 if q else 10.0,
        c_dur=0.2 if q else 2.0,
        scan_seeds=64 if q else 512, scan_dur=2.0 if q else 10.0,
        scan_widths=(32,) if q else (32, 64, 128, 256),
    )
    info = machine_info()
    log("# ehsa_jax simulate benchmark" + (" (--quick)" if q else ""))
    for k, v in info.items():
        log(f"  {k:12s} {v}")
    log(f"  {load()}")
    log(f"  simulate defaults: batch_size={BATCH}, chunk={CHUNK}, warmup={WARMUP} s; "
        f"1 realisation = {STEPS_PER_REAL} RK4 steps (100 s + warm-up)")
    car = ehsa_jax.sunswift_vii("table")
    rows, diag, notes = [], [], []
    loads = [os.getloadavg()[0]]
    section_load = {}
    t_start = time.perf_counter()

    # 1 + 2. simulate and baseline A, timed calls interleaved (the machine is shared)
    n, d = P["main_seeds"], P["main_dur"]
    steps = int(round((d + WARMUP) / DT))
    thr = default_workers(n)
    log(f"\n[1] simulate vs [2] baseline A (lax.scan RK4, same physics + statistics): {n} seeds x {d:g} s "
        f"(+{WARMUP:g} s warm-up), batch_size {BATCH}, float32, batches on {thr} thread(s) as simulate's default "
        f"workers; {reps} interleaved timed calls each ...")
    kw = dict(seeds=n, duration=d, wk=WK, dtype="float32")
    cases = {
        "simulate": lambda: ehsa_jax.simulate(car, SPEED, GD, control_variate=False, **kw),
        "A": lambda: run_scan(car, n, d, threads=thr),
    }
    if thr > 1:
        cases["simulate, workers=1"] = lambda: ehsa_jax.simulate(car, SPEED, GD, workers=1, control_variate=False, **kw)
        cases["A, 1 thread"] = lambda: run_scan(car, n, d, threads=1)
    first_call, times, cpu, out = {}, {k: [] for k in cases}, {k: [] for k in cases}, {}
    for k, f in cases.items():
        t0 = time.perf_counter(); out[k] = f(); first_call[k] = time.perf_counter() - t0
    for _ in range(reps):
        for k, f in cases.items():
            c0 = resource.getrusage(resource.RUSAGE_SELF)
            t0 = time.perf_counter(); out[k] = f(); times[k].append(time.perf_counter() - t0)
            c1 = resource.getrusage(resource.RUSAGE_SELF)
            cpu[k].append((c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) / times[k][-1])
    section_load["1+2"] = os.getloadavg()[0]
    ms = {k: per_real_ms(min(v), n, steps) for k, v in times.items()}
    res = out["simulate"]
    compile_s = first_call["simulate"] - min(times["simulate"])
    compile_a = first_call["A"] - min(times["A"])
    for k in cases:
        log(f"    {k:20s} first call {first_call[k]:.2f} s, then {', '.join(f'{t:.2f}' for t in times[k])} s; "
            f"{ms[k]:.2f} ms / realisation; CPU/wall {max(cpu[k]):.2f}")
    log(f"    simulate compile ~{compile_s:.2f} s, A compile ~{compile_a:.2f} s (first call - best later call); "
        f"failed {int(res.failed.sum())}; awz CoG mean {res.mean('awz_m_s2')[0]:.4f} m/s^2")
    diffs = compare_metrics(scan_metrics(*out["A"]), res)
    worst = max(diffs, key=diffs.get)
    log(f"    metrics of A vs simulate: max relative difference {diffs[worst]:.2e} ({worst})")
    a_ms = ms["A"]
    pairs = lambda x, y: ", ".join(f"{p / q:.2f}" for p, q in zip(times[x], times[y]))  # noqa: E731
    med = lambda x, y: float(np.median([p / q for p, q in zip(times[x], times[y])]))  # noqa: E731
    log(f"    ratio simulate / A = {ms['simulate'] / a_ms:.3f} (best of {reps}); per-call ratios {pairs('simulate', 'A')} "
        f"(median {med('simulate', 'A'):.2f})")
    rows.append(("simulate (MonitoredRK4 steps, CheckpointedScan)", f"{n} x {d:g} s", ms["simulate"], thr))
    rows.append(("A: lax.scan RK4 (same model + statistics)", f"{n} x {d:g} s", a_ms, thr))
    notes.append(f"simulate / A = {ms['simulate'] / a_ms:.3f} on the best of {reps} interleaved calls; ratios of "
                 f"neighbouring calls {pairs('simulate', 'A')} (median {med('simulate', 'A'):.2f}, the statistic least "
                 f"sensitive to other jobs); both run their {-(-n // BATCH)} batches on {thr} thread(s)")
    if thr > 1:
        ms1, a1 = ms["simulate, workers=1"], ms["A, 1 thread"]
        log(f"    one batch at a time: simulate(workers=1) / A(1 thread) = {ms1 / a1:.3f}; "
            f"threads speed-up: simulate x{ms1 / ms['simulate']:.2f}, A x{a1 / a_ms:.2f}")
        rows.append(("simulate, workers=1", f"{n} x {d:g} s", ms1, 1))
        rows.append(("A, 1 thread", f"{n} x {d:g} s", a1, 1))
        notes.append(f"one batch at a time: simulate(workers=1) / A(1 thread) = {ms1 / a1:.3f} "
                     f"(neighbouring calls {pairs('simulate, workers=1', 'A, 1 thread')}, median "
                     f"{med('simulate, workers=1', 'A, 1 thread'):.2f}); threads speed-up simulate x{ms1 / ms['simulate']:.2f}, "
                     f"A x{a1 / a_ms:.2f} (ideal x{thr} on an idle machine)")
    notes.append(f"compile time: simulate ~{compile_s:.1f} s (first call - best later call, {n} seeds x {d:g} s; "
                 f"includes the first-use compilation of its eager host-side JAX ops), baseline A ~{compile_a:.1f} s "
                 "(measured second, so those eager ops were already compiled)")
    notes.append(f"baseline A reproduces simulate's metrics to {diffs[worst]:.1e} (max relative difference over "
                 f"{', '.join(diffs)}; worst {worst})")

    # 3. baseline B
    nb_, db = P["b_seeds"], P["b_dur"]
    log(f"\n[3] baseline B (diffrax Tsit5, constant step, SaveAt(t1), no metrics): {nb_} seeds x {db:g} s ...")
    first_b, best_b, ts_b, (_, steps_b) = timed(lambda: run_tsit5(car, nb_, db), reps)
    b_ms = per_real_ms(best_b, nb_, steps_b)
    log(f"    first call {first_b:.2f} s, then {', '.join(f'{t:.2f}' for t in ts_b)} s; {b_ms:.2f} ms / realisation (scaled)")
    rows.append(("B: diffrax Tsit5, ConstantStepSize, no metrics", f"{nb_} x {db:g} s, scaled", b_ms,
                 default_workers(nb_)))

    # 4. baseline C
    dc = P["c_dur"]
    log(f"\n[4] baseline C (SciPy solve_ivp RK45 rtol 1e-6 atol 1e-9, float64 NumPy): 1 seed x {dc:g} s of road ...")
    ci = scipy_case(car, 0, dc, check=not q)  # the check compiles a float64 simulate: not in --quick
    c_ms = 1e3 * ci["wall_s"] * (STEPS_PER_REAL * DT) / dc
    log(f"    {ci['wall_s']:.2f} s, {ci['nfev']} RHS evaluations (~{ci['steps']} steps, success {ci['success']}); "
        f"{c_ms:.0f} ms / realisation (x{STEPS_PER_REAL * DT / dc:g})")
    rows.append(("C: SciPy solve_ivp RK45 (NumPy, float64)", f"1 x {dc:g} s, scaled", c_ms, 1))
    if not q:
        log(f"    check vs simulate(float64, record): max |stroke diff| = {ci['stroke_maxdiff_rel_rms']:.1e} x RMS, "
            f"max |a_w heave diff| = {ci['aw_heave_maxdiff_rel_rms']:.1e} x RMS")
        notes.append(f"SciPy: {ci['nfev']} RHS evaluations for {dc:g} s (atol 1e-9); its stroke history matches "
                     f"simulate(dtype='float64', record=True) to {ci['stroke_maxdiff_rel_rms']:.1e} x RMS "
                     f"(a_w heave {ci['aw_heave_maxdiff_rel_rms']:.1e} x RMS): the RK4 error at dt = 1 ms, the "
                     "difference does not shrink with a tighter SciPy tolerance")

    # 5. memory
    if not q:
        log(f"\n[5] peak memory: simulate 1024 seeds x 100 s in a subprocess (two calls) ... ({load()})")
        mem = memory_case(1024, 100.0, reps=2)
        loads.append(os.getloadavg()[0])
        rss = mem["hwm_peak_kib"] / 1024
        section_load['5'] = os.getloadavg()[0]
        tv = mem["time_v_maxrss_kib"]
        comp = mem["first_s"] - mem["second_s"]
        log(f"    peak RSS {rss:.0f} MiB (VmHWM; /usr/bin/time -v: {tv / 1024 if tv else float('nan'):.0f} MiB; "
            f"{mem['hwm_import_kib'] / 1024:.0f} MiB after importing jax + ehsa_jax); "
            f"first call {mem['first_s']:.1f} s, second {mem['second_s']:.1f} s -> compile ~{comp:.1f} s; "
            f"failed {mem['n_failed']}")
        m_ms = 1e3 * mem["second_s"] / 1024
        rows.append(("simulate, 1024 seeds (subprocess, 1 call)", "1024 x 100 s", m_ms, default_workers(1024)))
        notes.append(f"1024 seeds x 100 s: peak RSS {rss:.0f} MiB (target < 1024 MiB; "
                     f"{mem['hwm_import_kib'] / 1024:.0f} MiB after importing jax + ehsa_jax), compile ~{comp:.1f} s, "
                     f"run {mem['second_s']:.1f} s")
    else:
        log("\n[5] peak memory: skipped (--quick)")

    # 6. batch-width scan
    ns, dsn = P["scan_seeds"], P["scan_dur"]
    steps_s = int(round((dsn + WARMUP) / DT))
    log(f"\n[6] batch_size scan: simulate and A, {ns} seeds x {dsn:g} s, batches on simulate's default threads ...")
    scan_rows = []
    for w in P["scan_widths"]:
        thr_w = default_workers(ns, w)
        call_w = lambda w=w: ehsa_jax.simulate(car, SPEED, GD, seeds=ns, duration=dsn, wk=WK, batch_size=w, control_variate=False)  # noqa: E731
        call_wa = lambda w=w, t=thr_w: run_scan(car, ns, dsn, batch_size=w, threads=t)  # noqa: E731
        t0 = time.perf_counter(); call_w(); f_ = time.perf_counter() - t0
        call_wa()
        tw, twa = [], []
        for _ in range(max(reps, 2)):
            t0 = time.perf_counter(); call_w(); tw.append(time.perf_counter() - t0)
            t0 = time.perf_counter(); call_wa(); twa.append(time.perf_counter() - t0)
        ms_w, msa = per_real_ms(min(tw), ns, steps_s), per_real_ms(min(twa), ns, steps_s)
        scan_rows.append((w, -(-ns // w), thr_w, ms_w, msa, f_ - min(tw)))
        log(f"    batch_size {w:4d} ({-(-ns // w)} batches, {thr_w} threads): simulate {ms_w:.2f} ms / realisation "
            f"(compile ~{f_ - min(tw):.1f} s), A {msa:.2f} ms, ratio {ms_w / msa:.2f}")
    best_w = min(scan_rows, key=lambda r: r[3])[0]
    section_load['6'] = os.getloadavg()[0]
    loads.append(os.getloadavg()[0])

    # 7. diagnostics: where the time goes, and what the library leaves on the table
    log(f"\n[7] diagnostics ({n} seeds x {d:g} s unless stated) ...")
    f_r, b_r, _, _ = timed(lambda: run_road(car, n, d), reps)
    r_ms = per_real_ms(b_r, n, steps)
    a1_ms, a1_name = (ms["A, 1 thread"], "A, 1 thread") if "A, 1 thread" in ms else (a_ms, "A")
    log(f"    road generator alone (Road.advance per chunk, one batch at a time): {r_ms:.2f} ms / realisation "
        f"= {r_ms / a1_ms:.0%} of {a1_name}")
    diag.append(("road generator alone (Road.advance per chunk, 1 thread)", r_ms, 1))
    if not q:
        tiny = dict(seeds=32, duration=10 * DT, warmup=0.0, wk=WK)
        _, b_h, _, _ = timed(lambda: ehsa_jax.simulate(car, SPEED, GD, control_variate=False, **tiny), max(reps, 3))
        log(f"    fixed cost of one simulate call (32 seeds x 10 steps, compiled): {1e3 * b_h:.1f} ms")
        diag.append(("fixed cost of one simulate call (32 seeds x 10 steps; ms per call, not per realisation)",
                     1e3 * b_h, None))
    if not q:
        d2 = dsn + 1.0
        t0 = time.perf_counter()
        ehsa_jax.simulate(car, SPEED, GD, seeds=BATCH, duration=d2, wk=WK, control_variate=False)
        t_new = time.perf_counter() - t0
        t0 = time.perf_counter()
        ehsa_jax.simulate(car, SPEED, GD, seeds=BATCH, duration=d2, wk=WK, control_variate=False)
        t_again = time.perf_counter() - t0
        verdict = "recompiles" if t_new - t_again > 0.5 else "no recompile (step counts at run time)"
        log(f"    new duration {d2:g} s (else identical): first call {t_new:.2f} s, again {t_again:.2f} s "
            f"-> {verdict} ({t_new - t_again:.1f} s)")
        notes.append(f"changing only the duration ({dsn:g} -> {d2:g} s): {verdict}, first call {t_new:.2f} s vs "
                     f"{t_again:.2f} s again (was 6.3 s vs 0.7 s with one program per duration)")
    loads.append(os.getloadavg()[0])

    section_load["7"] = os.getloadavg()[0]
    total = time.perf_counter() - t_start
    log(f"\n  {load()}; benchmark wall time {total:.0f} s")
    busy = [k for k, v in section_load.items() if v > (os.cpu_count() or 1) + 0.5]
    if busy:
        msg = (f"WARNING: 1-min load average above the core count after section(s) {', '.join(busy)} "
               f"({', '.join(f'{section_load[k]:.1f}' for k in busy)}): other jobs shared the CPUs, those numbers are inflated")
        log("  " + msg)
        notes.append(msg)
    spread = f"1-min load average during the run {min(loads):.1f} .. {max(loads):.1f} (2 cores, shared machine)"
    notes.append(spread)

    a1_ms = ms.get("A, 1 thread", a_ms)
    table = [f"| case | size (seeds x s) | threads | ms per 100-s realisation | ratio to A ({thr} thread(s)) "
             "| ratio to A, 1 thread |", "|---|---|---:|---:|---:|---:|"]
    for name, size, t_ms, th in rows:
        table.append(f"| {name} | {size} | {th} | {t_ms:,.2f} | {t_ms / a_ms:,.2f} | {t_ms / a1_ms:,.2f} |")
    wtable = ["| batch_size | batches | threads | simulate, ms per 100-s realisation | A, ms | simulate / A "
              "| simulate compile s |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for w, nbat, th, ms_w, msa, c in scan_rows:
        wtable.append(f"| {w}{' (default)' if w == BATCH else ''} | {nbat} | {th} | {ms_w:.2f} | {msa:.2f} "
                      f"| {ms_w / msa:.2f} | {c:.1f} |")
    dtable = ["| diagnostic | ms per 100-s realisation | ratio to A, 1 thread |", "|---|---:|---:|"]
    for name, t_ms, th in diag:
        dtable.append(f"| {name} | {t_ms:.2f} | {'' if th is None else f'{t_ms / a1_ms:.2f}'} |")
    log("\n" + "\n".join(table))
    log(f"\nbatch_size scan ({ns} seeds x {dsn:g} s, scaled): fastest {best_w}\n" + "\n".join(wtable))
    log("\n" + "\n".join(dtable))
    if not args.no_write:
        write_section(info, table, wtable, dtable, notes, q, ns, dsn, total)
        log(f"\nwrote {RESULTS}")


def write_section(info, table, wtable, dtable, notes, quick, ns, dsn, total):
    body = [
        "`python benchmarks/bench_simulate.py" + (" --quick" if quick else "") + "`: Sunswift VII full car, table "
        "dampers, float32, 60 km/h, Gd = 64e-6 m^3, Wk iso2631, dt = 1 ms, "
        f"batch_size {BATCH}, chunk {CHUNK}. One realisation = 100 s measured + {WARMUP:g} s warm-up "
        f"= {STEPS_PER_REAL} RK4 steps; cases run on fewer steps/seeds are scaled linearly. Times are the "
        "best of the repeated calls after a warm-up call; all baselines were measured in the same run.",
        "",
        *table,
        "",
        f"batch_size scan (simulate, {ns} seeds x {dsn:g} s, scaled to 100 s):",
        "",
        *wtable,
        "",
        "Diagnostics (same run):",
        "",
        *dtable,
        "",
        *[f"- {n}" for n in notes],
        f"- benchmark wall time {total:.0f} s",
    ]
    write_results("bench_simulate", "simulate", body, info=info, quick=quick)

if __name__ == "__main__":
    main()
