"""The trade-off of a controlled regenerative suspension: the Pareto front of harvested electrical
power vs a_wz(CoG) for the best passive resistance and each feedback policy (``docs/control.md``,
issue 21 item 3).

Method (forward runs only, no optimiser):

1. **Scan** each policy's parameters on a grid, every grid point a parameter set (a column block)
   of one compiled ``simulate`` call per policy structure: passive R on a log grid inside the
   converter's range, skyhook c_sky and groundhook c_ground on a log grid of coefficients, hybrid
   on the 2-D grid ({0} + a coarser log grid)^2 together with the skyhook and groundhook lines (a
   hybrid law contains both). Skyhook and groundhook run as ``Hybrid(c, 0)`` and ``Hybrid(0, c)``
   (the same law: -c v_b + 0 v_w is -c v_b exactly), so the three share one program.
2. **Select** on the training seeds: the feasible points (RMS xi <= ``xi_rms_max`` at each axle,
   a_wz(CoG) <= ``awz_limit`` when given) not dominated by another feasible point of the same
   policy (more or equal power and less or equal a_wz, one of them strictly).
3. **Evaluate** the selected points on held-out seeds (ids after the training ones, run in the same
   call; the selection never sees them): mean ± sem of the power, a_wz(CoG) and RMS xi per axle.
4. **Compare** with the passive front on the same held-out seeds: at a policy point of held-out
   a_wz A_i, the passive front's power at A_i (linear interpolation between the two passive front
   points around A_i, ordered by held-out a_wz) and the gain P_i - P_passive(A_i); the comfort gain
   at equal power likewise, A_passive(P_i) - A_i. Standard errors by the delta method, paired on
   the seeds: the gain's per-seed influence z_s = (y_is - k x_is) - (1 - w)(y_js - k x_js) -
   w (y_(j+1)s - k x_(j+1)s), whose mean is the gain (k the interpolant's slope, w its weight), so
   the noise of a_wz (or of the power) at both ends is in the sem. Beyond the passive front the
   staircase of its end point applies (a policy point less comfortable than every passive front
   point is compared with the front's most powerful point; one of less power than every point
   with its most comfortable one); a point more comfortable than every passive point has no
   power gain at equal comfort (None: no passive resistance gets there), one more powerful than
   every passive point no comfort gain at equal power. Each policy's headline point is chosen by
   its gain on the training seeds, then reported on the held-out seeds.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._io import JsonRecord
from .._limits import seed_count
from .._simulate import simulate
from .._stats import mean_sem
from .._validate import InputError, check_choice, check_int, check_positive
from ..dampers import AbstractPolicy, GeneratorDamper, Hybrid, Passive
from ..dampers._control import DEFAULT_SHARPNESS, plant_of
from ..road import classify
from ..solve import RunSpec, run_spec
from ..vehicle import FullCar, QuarterCar
from ._control import controlled_car, damper_fields
from ._design import XI_RMS_MAX
from ._problem import check_plain_road, check_point

FRONT_POLICIES = ("passive", "skyhook", "groundhook", "hybrid")
"""The policies ``control_front`` scans (``dampers.make_policy``'s names without the learned ones)."""
MAX_GRID = 64
"""The most grid points per axis."""


def _generator(car) -> GeneratorDamper:
    d = car.damper if isinstance(car, QuarterCar) else car.damper_front
    if not isinstance(d, GeneratorDamper):
        raise InputError(f"vehicle must have generator dampers (damper 'ehsa'); its damper is {type(d).__name__}")
    return d


def passive_grid(resistance_range, n: int, dtype: str = "float64") -> np.ndarray:
    """``n`` resistances (ohm) log-spaced where the converter's smooth clip is exact (``dampers.
    smooth_clip``): [R_min + s, R_max - s], s = sharpness (R_max - R_min), inset by a rounding margin."""
    lo, hi = (float(v) for v in resistance_range)
    s = DEFAULT_SHARPNESS * (hi - lo)
    inset = 1e-9 if dtype == "float64" else 1e-5
    return np.geomspace((lo + s) * (1 + inset), (hi - s) * (1 - inset), n)


def coefficient_range(generator: GeneratorDamper, resistance_range) -> tuple[float, float]:
    """The default coefficients of the force policies (N s/m at the damper): from the damping at
    R_max to 3x the damping at R_min, c = K^2 / (R_i + R)."""
    lo, hi = (float(v) for v in resistance_range)
    k2 = float(np.asarray(plant_of(generator, lo, hi).gain).ravel()[0])
    ri = float(np.asarray(generator.internal_resistance).ravel()[0])
    return k2 / (ri + hi), 3.0 * k2 / (ri + lo)


def _pareto(power: np.ndarray, awz: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """Indices of the feasible points no other feasible point dominates (power >=, a_wz <=, one
    strictly), ordered by a_wz."""
    idx = np.flatnonzero(feasible)
    keep = []
    for i in idx:
        dom = (power[idx] >= power[i]) & (awz[idx] <= awz[i]) & ((power[idx] > power[i]) | (awz[idx] < awz[i]))
        if not np.any(dom):
            keep.append(i)
    keep = np.asarray(keep, int)
    return keep[np.lexsort((-power[keep], awz[keep]))] if keep.size else keep


def interpolated_gain(x_i, y_i, x_ref, y_ref, flat: str):
    """The gain y_i - f(x_i) of a point over the reference front f through the points (x_ref,
    y_ref) (K, n) per seed: linear between the two reference points around mean(x_i) (ordered by
    their mean x), and beyond the reference's range on the ``flat`` side ("above" or "below")
    the value of its last point there (the front's staircase: a passive point of better comfort
    and more power also qualifies). ((mean, sem) of the gain by the delta method, paired on the n
    seeds; f's value at mean(x_i); True when interpolated, False on the staircase), or None on the
    other side of the range."""
    x_i, y_i, x_ref, y_ref = (np.asarray(v, float) for v in (x_i, y_i, x_ref, y_ref))
    xm, xr, yr = x_i.mean(), x_ref.mean(-1), y_ref.mean(-1)
    order = np.argsort(xr, kind="stable")
    xr, yr, x_ref, y_ref = xr[order], yr[order], x_ref[order], y_ref[order]
    end = None
    if xm >= xr[-1]:
        end = xr.size - 1 if flat == "above" or xm == xr[-1] else None
    elif xm <= xr[0]:
        end = 0 if flat == "below" or xm == xr[0] else None
    if end is not None or xr.size < 2:
        if end is None:
            return None
        m, s = mean_sem(y_i - y_ref[end])
        return (float(m), float(s)), float(yr[end]), False
    if not xr[0] < xm < xr[-1]:
        return None
    j = int(min(max(np.searchsorted(xr, xm, side="right") - 1, 0), xr.size - 2))
    w = (xm - xr[j]) / (xr[j + 1] - xr[j])  # xr[j] <= xm < xr[j + 1]: no division by 0
    k = (yr[j + 1] - yr[j]) / (xr[j + 1] - xr[j])
    z = (y_i - k * x_i) - (1 - w) * (y_ref[j] - k * x_ref[j]) - w * (y_ref[j + 1] - k * x_ref[j + 1])
    m, s = mean_sem(z)
    return (float(m), float(s)), float((1 - w) * yr[j] + w * yr[j + 1]), True


@dataclasses.dataclass
class FrontResult(JsonRecord):
    """The Pareto fronts of ``control_front``.

    ``fronts`` {policy: [point]}, each point {"parameters": {name: value}, "training": {output:
    mean}, "held_out": {output: (mean, sem)}, and for every policy but passive "power_gain_W" (the
    gain over the passive front at equal held-out a_wz, (mean, sem) W, or None where no passive
    point is that comfortable), "passive_power_W" (the passive front's power there),
    "awz_gain_m_s2" (A_passive(P_i) - A_i at equal power, > 0: more comfortable),
    "passive_awz_m_s2", "power_gain_interpolated" and "awz_gain_interpolated" (False: compared
    with the passive front's end point, the staircase)}; outputs ``power_electrical_W`` (total of
    all dampers, W), ``awz_m_s2[CoG]`` (m/s^2), ``xi_rms[front]``, ``xi_rms[rear]`` (or
    ``xi_rms[Q]``); ``scan`` {policy: {"parameters": [...], "training": {output: [...]},
    "feasible": [...], "front": [indices]}} every grid point on the training seeds; ``best``
    {policy: {"power_gain_W", "awz_gain_m_s2": among the front points inside the passive front's
    range (interpolated: truly equal comfort or power), the one of largest training gain, and its
    held-out gain; None if there is none}}; ``at_passive`` {policy: [{"passive_point": j,
    "power_gain_W": the policy front's power at the held-out a_wz of passive front point j minus
    its power, "awz_gain_m_s2": its a_wz minus the policy front's at its power (both > 0: the
    policy is better; the policy front's staircase beyond its ends), "policy_power_W",
    "policy_awz_m_s2", "power_gain_interpolated", "awz_gain_interpolated"}]} (the other view:
    from the passive design's side); ``inputs``; ``timing_s``."""

    fronts: dict
    scan: dict
    best: dict
    at_passive: dict
    inputs: dict
    timing_s: dict

    def rows(self) -> list[dict]:
        """One row per front point (the CSV): policy, parameters, held-out mean and sem of every
        output, the gains and their sems (empty where undefined)."""
        out = []
        for pol, pts in self.fronts.items():
            for i, p in enumerate(pts):
                row = {"policy": pol, "point": i, "parameters": " ".join(f"{k}={v:.6g}" for k, v in p["parameters"].items())}
                for k, (m, s) in p["held_out"].items():
                    row[k], row[f"{k}_sem"] = m, s
                for k in ("power_gain_W", "awz_gain_m_s2"):
                    g = p.get(k)
                    row[k], row[f"{k}_sem"] = (g[0], g[1]) if g is not None else ("", "")
                out.append(row)
        return out


def _candidates(policies, resistance_range, n_resistance, n_coefficient, n_hybrid, crange, dtype, extra):
    """[(group name, [(policy name, parameters, {field: policy} or policy)])]: one group per
    policy structure (one compiled program each)."""
    groups = []
    if "passive" in policies:
        groups.append(("passive", [("passive", {"resistance_ohm": float(r)}, Passive(float(r)))
                                   for r in passive_grid(resistance_range, n_resistance, dtype)]))
    force = [p for p in policies if p != "passive"]
    if force:
        fine = np.geomspace(*crange, n_coefficient)
        pts: dict[tuple, set] = {}
        if "skyhook" in force or "hybrid" in force:
            for c in fine:
                pts.setdefault((float(c), 0.0), set()).update({"skyhook", "hybrid"})
        if "groundhook" in force or "hybrid" in force:
            for c in fine:
                pts.setdefault((0.0, float(c)), set()).update({"groundhook", "hybrid"})
        if "hybrid" in force:
            coarse = [0.0] + np.geomspace(*crange, n_hybrid).tolist()
            for s in coarse:
                for g in coarse:
                    pts.setdefault((float(s), float(g)), set()).add("hybrid")
        cands = []
        for (s, g), names in pts.items():
            for name in sorted(names & set(force)):
                par = {"sky_N_s_m": s} if name == "skyhook" else {"ground_N_s_m": g} if name == "groundhook" else {
                    "sky_N_s_m": s, "ground_N_s_m": g}
                cands.append((name, par, (s, g)))
        # one run per distinct (s, g): the candidates of several policies share its columns
        groups.append(("hybrid-family", cands))
    for name, pols in (extra or {}).items():
        pols = list(pols)
        if not pols:
            raise InputError(f"extra[{name!r}] must list at least one policy")
        cands = []
        for k, p in enumerate(pols):
            per_axle = p if isinstance(p, Mapping) else None
            one = next(iter(p.values())) if per_axle else p
            if not isinstance(one, AbstractPolicy):
                raise InputError(f"extra[{name!r}] must hold dampers.AbstractPolicy objects (or {{axle field: policy}}); "
                                 f"got {type(one).__name__}")
            cands.append((name, {"candidate": k}, p))
        groups.append((name, cands))
    return groups


def _car_of(car, policy, resistance_range, efficiency, lag):
    """The controlled car of one candidate: a policy, a (c_sky, c_ground) pair (``Hybrid``) or
    {axle field: policy}."""
    if isinstance(policy, tuple):
        policy = Hybrid(sky=jnp.asarray(policy[0]), ground=jnp.asarray(policy[1]))
    if isinstance(policy, Mapping):
        first = next(iter(policy.values()))
        out = controlled_car(car, first, resistance_range, efficiency, lag)
        fields = damper_fields(car)
        if set(policy) != set(fields):
            raise InputError(f"a per-axle policy must name the fields {', '.join(fields)}; got {sorted(policy)}")
        return eqx.tree_at(lambda c: [getattr(c, f).load.policy for f in fields], out, [policy[f] for f in fields])
    return controlled_car(car, policy, resistance_range, efficiency, lag)


def _outputs(res, full: bool) -> dict:
    """Per-seed outputs {name: (P, n)} of a simulate result: total electrical power (W), a_wz at
    the CoG, RMS xi per axle (the mean of its corners, as ``reduce_outputs``)."""
    m = res.metrics
    out = {"power_electrical_W": np.sum(m["power_electrical_W"], axis=-1), "awz_m_s2[CoG]": m["awz_m_s2"][..., 0]}
    xi = m["xi_rms"]
    if full:
        out["xi_rms[front]"] = 0.5 * (xi[..., 0] + xi[..., 1])
        out["xi_rms[rear]"] = 0.5 * (xi[..., 2] + xi[..., 3])
    else:
        out["xi_rms[Q]"] = xi[..., 0]
    return out


def control_front(
    car: FullCar | QuarterCar,
    policies: Sequence[str] = FRONT_POLICIES,
    speed: float | ArrayLike | None = None,
    gd: float | ArrayLike | None = None,
    *,
    resistance_range: tuple[float, float] = (0.05, 20.0),
    efficiency: float = 1.0,
    lag: float = 0.0,
    xi_rms_max: float = XI_RMS_MAX,
    awz_limit: float | None = None,
    n_resistance: int = 12,
    n_coefficient: int = 12,
    n_hybrid: int = 6,
    coefficients: tuple[float, float] | None = None,
    extra: Mapping[str, Sequence] | None = None,
    seeds: int = 16,
    held_out_seeds: int = 16,
    seed: int = 0,
    duration: float = 10.0,
    dtype: str = "float64",
    spec: RunSpec | None = None,
    **kw,
) -> FrontResult:
    """Pareto fronts of electrical power (W, into storage, all dampers) vs a_wz(CoG) (m/s^2) of the
    generator dampers of ``car`` (damper "ehsa") behind a controlled converter within
    ``resistance_range`` (ohm; ``efficiency``, actuator ``lag`` s) at ``speed`` (m/s) and ``gd``
    (m^3), for each of ``policies`` (``FRONT_POLICIES``), with the gain over the passive front at
    equal comfort and at equal power.

    Grids: ``n_resistance`` passive resistances (``passive_grid``), ``n_coefficient`` skyhook and
    groundhook coefficients log-spaced over ``coefficients`` (N s/m at the damper; default
    ``coefficient_range``), the hybrid on ({0} + ``n_hybrid`` of them)^2 and both lines. ``extra``
    {name: [policy or {axle field: policy}, ...]} adds candidates of other laws (e.g. the optima
    of ``optimise_control`` at several limits), one structure per name. Selection on ``seeds``
    training seeds (ids ``seed`` ..) with RMS xi <= ``xi_rms_max`` per axle (and a_wz <=
    ``awz_limit`` when given), evaluation on ``held_out_seeds`` further ids, ``duration`` s each;
    contact loss and the tyre envelope off, as in ``optimise_control``. See the module docstring
    for the method.
    """
    t_start = time.perf_counter()
    check_choice("dtype", dtype, ("float32", "float64"))
    if isinstance(policies, str):
        policies = (policies,)
    policies = tuple(policies)
    if not policies and not extra:
        raise InputError(f"policies must name at least one of {', '.join(FRONT_POLICIES)}")
    for p in policies:
        check_choice("policies", p, FRONT_POLICIES)
    if len(set(policies)) != len(policies):
        raise InputError(f"policies must not repeat a name; got {list(policies)}")
    spec = run_spec(spec, duration=duration, dtype=dtype, **kw).replace(contact_loss=False, envelope=False)
    check_plain_road("control_front", spec)
    n_train = seed_count(seeds, seed)
    if n_train < 2:
        raise InputError(f"seeds must be a count >= 2; got {seeds!r}")
    n_held = check_int("held_out_seeds", held_out_seeds, lo=2, hi=100000)
    n_resistance = check_int("n_resistance", n_resistance, lo=2, hi=MAX_GRID)
    n_coefficient = check_int("n_coefficient", n_coefficient, lo=2, hi=MAX_GRID)
    n_hybrid = check_int("n_hybrid", n_hybrid, lo=1, hi=16)
    check_positive("xi_rms_max", xi_rms_max)
    if awz_limit is not None:
        check_positive("awz_limit", awz_limit, "m/s^2")
    if np.shape(resistance_range) != (2,):
        raise InputError(f"resistance_range must be (R_min, R_max) ohm; got {resistance_range!r}")
    check_positive("resistance_range", resistance_range, "ohm")
    if not float(resistance_range[0]) < float(resistance_range[1]):
        raise InputError(f"resistance_range must have R_min < R_max (ohm); got {tuple(resistance_range)}")
    if not isinstance(car, (FullCar, QuarterCar)):
        raise InputError(f"vehicle must be a FullCar or QuarterCar; got {type(car).__name__}")
    gen = _generator(car)
    crange = coefficient_range(gen, resistance_range) if coefficients is None else coefficients
    if np.shape(crange) != (2,) or not 0 < float(crange[0]) < float(crange[1]):
        raise InputError(f"coefficients must be (lo, hi) N s/m with 0 < lo < hi; got {coefficients!r}")
    crange = (float(crange[0]), float(crange[1]))
    check_point("control_front", controlled_car(car, Passive(1.0), resistance_range, efficiency, lag), speed, gd,
                n_train + n_held, seed)
    full = isinstance(car, FullCar)
    groups = _candidates(policies, resistance_range, n_resistance, n_coefficient, n_hybrid, crange, dtype, extra)
    ids = np.arange(seed, seed + n_train + n_held)
    train, held = slice(0, n_train), slice(n_train, n_train + n_held)

    timing, per_seed = {}, {}  # per_seed {policy: (outputs {name: (K, n)}, parameters [K])}
    for gname, cands in groups:
        if gname == "hybrid-family":
            keys = list(dict.fromkeys(c[2] for c in cands))
            runs = [_car_of(car, k, resistance_range, efficiency, lag) for k in keys]
            where = [keys.index(c[2]) for c in cands]
        else:
            runs = [_car_of(car, c[2], resistance_range, efficiency, lag) for c in cands]
            where = list(range(len(cands)))
        t0 = time.perf_counter()
        # parameter sets of one program, unless a policy has matrix leaves (an MLP's weights do not
        # stack as columns): then one car per run (the same program, compiled once)
        stack = all(np.ndim(v) <= 1 for v in jax.tree.leaves([c[2] for c in cands]))
        ys, offset = [], 0
        for batch in ([runs] if stack else runs):
            res = simulate(batch, float(speed), float(gd), seeds=ids, spec=spec, control_variate=False)
            failed, y = np.asarray(res.failed), _outputs(res, full)
            if not stack:  # one car: add the parameter-set axis
                failed, y = failed[None], {k: v[None] for k, v in y.items()}
            if np.any(failed):
                bad = np.argwhere(failed)[0]
                c = cands[where.index(offset + int(bad[0]))]
                raise InputError(f"control_front: the run of {c[0]} {c[1]} failed (non-finite) on seed {ids[bad[1]]}; "
                                 "narrow the grid or shorten dt")
            ys.append(y)
            offset += len(failed)
        timing[gname] = time.perf_counter() - t0
        y = {k: np.concatenate([d[k] for d in ys], axis=0) for k in ys[0]}
        for name in dict.fromkeys(c[0] for c in cands):
            rows = [w for c, w in zip(cands, where) if c[0] == name]
            per_seed[name] = ({k: v[rows] for k, v in y.items()}, [c[1] for c in cands if c[0] == name])

    names = list(next(iter(per_seed.values()))[0])
    xi_names = [k for k in names if k.startswith("xi_rms")]
    fronts, scan, best, front_seeds, at_passive = {}, {}, {}, {}, {}
    for pol, (y, params) in per_seed.items():
        tr = {k: v[:, train].mean(axis=-1) for k, v in y.items()}
        feasible = np.all([tr[k] <= xi_rms_max for k in xi_names], axis=0)
        if awz_limit is not None:
            feasible &= tr["awz_m_s2[CoG]"] <= awz_limit
        idx = _pareto(tr["power_electrical_W"], tr["awz_m_s2[CoG]"], feasible)
        scan[pol] = {"parameters": params, "training": {k: v.tolist() for k, v in tr.items()},
                     "feasible": feasible.tolist(), "front": idx.tolist()}
        front_seeds[pol] = {k: v[idx] for k, v in y.items()}
        fronts[pol] = [{"parameters": params[i], "training": {k: float(tr[k][i]) for k in names},
                        "held_out": {k: tuple(float(v) for v in mean_sem(y[k][i, held])) for k in names}}
                       for i in idx]

    if "passive" in fronts and len(fronts["passive"]) >= 1:
        ref = front_seeds["passive"]
        P, A = "power_electrical_W", "awz_m_s2[CoG]"
        for pol, pts in fronts.items():
            if pol == "passive":
                continue
            ys = front_seeds[pol]
            train_gain = {"power_gain_W": [], "awz_gain_m_s2": []}
            for i, pt in enumerate(pts):
                for part, store in ((held, pt), (train, None)):
                    g_p = interpolated_gain(ys[A][i, part], ys[P][i, part], ref[A][:, part], ref[P][:, part], "above")
                    g_a = interpolated_gain(ys[P][i, part], ys[A][i, part], ref[P][:, part], ref[A][:, part], "below")
                    if store is not None:
                        pt["power_gain_W"] = None if g_p is None else g_p[0]
                        pt["passive_power_W"] = None if g_p is None else g_p[1]
                        pt["power_gain_interpolated"] = None if g_p is None else g_p[2]
                        pt["awz_gain_m_s2"] = None if g_a is None else (-g_a[0][0], g_a[0][1])
                        pt["passive_awz_m_s2"] = None if g_a is None else g_a[1]
                        pt["awz_gain_interpolated"] = None if g_a is None else g_a[2]
                    else:  # the headline: interpolated points only (equal comfort, equal power)
                        train_gain["power_gain_W"].append(-np.inf if g_p is None or not g_p[2] else g_p[0][0])
                        train_gain["awz_gain_m_s2"].append(-np.inf if g_a is None or not g_a[2] else -g_a[0][0])
            # the other view: at each passive front point, the policy's front at its comfort / power
            at_passive[pol] = []
            for j in range(ref[P].shape[0]):
                g_p = interpolated_gain(ref[A][j, held], ref[P][j, held], ys[A][:, held], ys[P][:, held], "above")
                g_a = interpolated_gain(ref[P][j, held], ref[A][j, held], ys[P][:, held], ys[A][:, held], "below")
                at_passive[pol].append({
                    "passive_point": j,
                    "power_gain_W": None if g_p is None else (-g_p[0][0], g_p[0][1]),
                    "policy_power_W": None if g_p is None else g_p[1],
                    "power_gain_interpolated": None if g_p is None else g_p[2],
                    "awz_gain_m_s2": None if g_a is None else g_a[0],
                    "policy_awz_m_s2": None if g_a is None else g_a[1],
                    "awz_gain_interpolated": None if g_a is None else g_a[2]})
            best[pol] = {}
            for k, v in train_gain.items():
                if v and np.max(v) > -np.inf:
                    i = int(np.argmax(v))
                    best[pol][k] = {"point": i, "parameters": pts[i]["parameters"], "training": float(v[i]),
                                    "held_out": pts[i][k], "held_out_awz_m_s2": pts[i]["held_out"][A],
                                    "held_out_power_W": pts[i]["held_out"][P]}
                else:
                    best[pol][k] = None
    timing["total"] = time.perf_counter() - t_start
    inputs = dict(speed_m_s=float(speed), gd_m3=float(gd), iso_class=classify(float(gd)), car=type(car).__name__,
                  policies=list(policies) + list(extra or {}), training_seeds=ids[train].tolist(),
                  held_out_seeds=ids[held].tolist(), duration_s=float(spec.duration), warmup_s=float(spec.warmup),
                  dt_s=float(spec.dt), resistance_range_ohm=[float(v) for v in resistance_range],
                  coefficient_range_N_s_m=list(crange), n_resistance=n_resistance, n_coefficient=n_coefficient,
                  n_hybrid=n_hybrid, efficiency=float(efficiency), lag_s=float(lag), xi_rms_max=float(xi_rms_max),
                  awz_limit_m_s2=None if awz_limit is None else float(awz_limit), dtype=dtype)
    return FrontResult(fronts=fronts, scan=scan, best=best, at_passive=at_passive, inputs=inputs, timing_s=timing)
