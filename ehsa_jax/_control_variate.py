"""Control-variate Monte Carlo with the exact linear car as companion (issue 17).

A linear "companion" car driven by the same road noise as the nonlinear car gives, per seed,
a metric x strongly correlated with the nonlinear car's y, and the spectral engine gives its
exact mean mu = E[x]. The control-variate estimate of E[y] over n seeds is

    m_cv = mean(y) - beta (mean(x) - mu),   beta = S_xy / S_xx  (least squares, same seeds),

the least-squares line of y on x evaluated at x = mu (Glasserman, *Monte Carlo Methods in
Financial Engineering*, 2004, section 4.1). Its standard error is the regression one,

    sem^2 = s^2 (1 / n + (mean(x) - mu)^2 / S_xx),   s^2 = sum(residual^2) / (n - 2),

the n - 2 small-sample correction for the two fitted constants (mean and beta); intervals use
Student's t with n - 2 degrees of freedom (``interval``). Fitting beta on the same seeds biases
m_cv by O(1/n) only; the coverage test (tests/test_control_variate.py) measures it.

Which metrics (``_metrics.METRICS``):

* kind "mean" with an exact value (power_mean_W, power_electrical_W, tyre_power_W): y and x
  are the per-seed time means;
* kind "rms" with an exact value (power_rms_W, damper_velocity_rms_m_s, stroke_rms_m, xi_rms,
  awz_m_s2): the estimator works on the mean squares (y = rms^2 per seed, mu = exact rms^2),
  whose expectation the time average is unbiased for, and the RMS is sqrt(m_cv) with the
  delta-method error sem / (2 sqrt(m_cv)). The plain estimate beside it is the same quantity,
  sqrt(mean(rms^2)) (not the mean of the per-seed RMS, which ``SimResult.mean`` gives);
* no exact companion mean (extrema xi_max, stroke_min_m, stroke_max_m; first-crossing times):
  plain Monte Carlo, labelled "plain" in the output.

The companion (``AbstractControlVariate``): the nonlinear car with each table damper replaced
by a straight line through the origin, c_eq v, on the table's own velocity points (so the two
cars share one pytree structure and run as two parameter sets of one ``simulate`` call, on the
same seed ids, hence the same road noise). ``EquivalentLinear`` takes c_eq = E[F v] / E[v^2]
per axle from a pilot run on seeds disjoint from the estimate's (so the companion is a fixed
car given the pilot and its exact mean is exactly E[x]); ``FixedLinear`` takes given
coefficients (e.g. the report's 4550 / 6960 N s/m). A car whose dampers are all linear is its
own companion: the estimate is the exact spectral value, sem 0, from a single run.

Contact loss (``RunSpec.contact_loss`` is run-wide): the companion keeps its linear tyre, so it
runs in a second ``simulate`` call with ``contact_loss=False`` on the same seed ids (a seed's
road noise does not depend on the call); a per-column flag would put both in one batch again.
Friction, stops and a progressive tyre (``docs/suspension.md``): the companion is the car
without them (``linear_suspension``: the same leaves switched off; still an unbiased control
variate); tyre damping, linear, is kept in the companion and in its exact mean.
Generator dampers: the companion is the same generator without inductance (exactly viscous),
its torque constant scaled to c_eq; its exact electrical power is the load fraction times its
exact mean power.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
import typing

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._metrics import METRICS
from ._spectral import spectral_metrics
from ._limits import MAX_SEED
from ._validate import InputError, check_int
from .dampers import AbstractDamper, GeneratorDamper, LinearDamper, TableDamper, is_controlled
from .vehicle import QuarterCar

__all__ = ["AbstractControlVariate", "ControlVariateEstimate", "EquivalentLinear", "FixedLinear", "as_control_variate",
           "cv_mean_sem", "interval"]

MEAN_METRICS = tuple(m.name for m in METRICS if m.spectral and m.kind == "mean")
RMS_METRICS = tuple(m.name for m in METRICS if m.spectral and m.kind == "rms")
PLAIN_METRICS = tuple(m.name for m in METRICS if not m.spectral)


# --------------------------------------------------------------------------------------
# The estimator (pure, jit-able)


def cv_mean_sem(y, x, mu, ok=None) -> dict:
    """The control-variate mean of y with control x of known mean mu: pure and jit-able.

    ``y``, ``x``: per-seed values, seeds on the last axis (..., n); ``mu``: the exact mean of
    x (...); ``ok``: seeds to use (bool, broadcastable to y; None: every seed with finite y and
    x). Returns a dict of arrays (...): ``mean`` (m_cv), ``sem`` (regression standard error
    with n - 2 degrees of freedom, see the module docstring), ``beta``, ``rho`` (the per-seed
    correlation of y and x), ``plain_mean`` and ``plain_sem`` (mean(y) and s_y / sqrt(n)),
    ``n`` (seeds used) and ``dof`` (n - 2). Fewer than 3 seeds: sem NaN. When x equals y and
    mu is exact (a linear car, its own companion) the mean is mu and the sem 0.
    """
    y, x = jnp.asarray(y), jnp.asarray(x)
    y, x = jnp.broadcast_arrays(y, x)
    fin = jnp.isfinite(y) & jnp.isfinite(x)
    ok = fin if ok is None else fin & jnp.broadcast_to(jnp.asarray(ok, bool), y.shape)
    w = ok.astype(y.dtype)
    y0, x0 = jnp.where(ok, y, 0.0), jnp.where(ok, x, 0.0)
    n = w.sum(-1)
    nn = jnp.maximum(n, 1.0)
    ybar, xbar = (w * y0).sum(-1) / nn, (w * x0).sum(-1) / nn
    dy, dx = w * (y0 - ybar[..., None]), w * (x0 - xbar[..., None])
    sxx, syy, sxy = (dx * dx).sum(-1), (dy * dy).sum(-1), (dx * dy).sum(-1)
    pos = sxx > 0
    beta = jnp.where(pos, sxy / jnp.where(pos, sxx, 1.0), 0.0)
    mean = ybar - beta * (xbar - mu)
    resid = dy - beta[..., None] * dx
    s2 = jnp.maximum((resid * resid).sum(-1), 0.0) / jnp.maximum(n - 2.0, 1.0)
    lever = jnp.where(pos, (xbar - mu) ** 2 / jnp.where(pos, sxx, 1.0), 0.0)
    sem = jnp.where(n > 2, jnp.sqrt(s2 * (1.0 / nn + lever)), jnp.nan)
    plain_sem = jnp.where(n > 1, jnp.sqrt(syy / jnp.maximum(n - 1.0, 1.0) / nn), jnp.nan)
    den = jnp.sqrt(sxx * syy)
    rho = jnp.where(den > 0, sxy / jnp.where(den > 0, den, 1.0), jnp.where((syy == 0) & (sxx == 0), 1.0, 0.0))
    return dict(mean=mean, sem=sem, beta=beta, rho=rho, plain_mean=ybar, plain_sem=plain_sem, n=n, dof=n - 2.0)


def interval(mean, sem, dof, level: float = 0.95):
    """(lo, hi): the two-sided Student-t interval of ``level`` with ``dof`` degrees of freedom
    (host level, SciPy)."""
    from scipy import stats

    half = stats.t.ppf(0.5 + level / 2, np.maximum(np.asarray(dof, float), 1.0)) * np.asarray(sem, float)
    return np.asarray(mean) - half, np.asarray(mean) + half


_cv_jit = jax.jit(cv_mean_sem)


def cv_host(y, x, mu, ok=None) -> dict:
    """``cv_mean_sem`` in float64 on the host: numpy arrays."""
    with jax.enable_x64(True):
        return {k: np.asarray(v, float) for k, v in _cv_jit(y, x, mu, ok).items()}


def _rms_of(est: dict) -> dict:
    """An estimate of a mean square turned into one of the RMS (delta method)."""
    out = dict(est)
    for m, s in (("mean", "sem"), ("plain_mean", "plain_sem")):
        root = np.sqrt(np.maximum(est[m], 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            out[s] = np.where(root > 0, est[s] / (2.0 * root), 0.0 * est[s])
        out[m] = root
    return out


def estimate_metrics(y: dict, x: dict | None, exact: dict | None, failed) -> dict:
    """Per metric, the control-variate (or plain) estimate over the seeds.

    ``y``, ``x``: ``{name: (..., n_seeds, points)}`` of the nonlinear car and its companion
    (x None: the car is linear and is its own companion: x = y); ``exact``: ``{name: (...,
    points)}`` the companion's exact means (spectral metric names); ``failed`` (..., n_seeds).
    Returns ``{name: {"method", "mean", "sem", "plain_mean", "plain_sem", "beta", "rho",
    "reduction", "n", "dof"}}`` with arrays (..., points) on the host (the mean-square scale
    for "rms" metrics turned into RMS by the delta method).
    """
    ok = ~np.asarray(failed, bool)[..., None, :]
    out = {}
    for name, yv in y.items():
        yv = np.moveaxis(np.asarray(yv, float), -1, -2)  # (..., points, n)
        if name in PLAIN_METRICS or exact is None or name not in exact:
            est = cv_host(yv, yv, np.zeros(yv.shape[:-1]), ok)
            est.update(mean=est["plain_mean"], sem=est["plain_sem"], beta=np.zeros_like(est["mean"]),
                       rho=np.full_like(est["mean"], np.nan))
            method = "plain"
        else:
            xv = yv if x is None else np.moveaxis(np.asarray(x[name], float), -1, -2)
            mu = np.asarray(exact[name], float)
            sq = name in RMS_METRICS
            if sq:
                yv, xv, mu = yv**2, xv**2, mu**2
            est = cv_host(yv, xv, mu, ok)
            if x is None:  # a linear car: the estimate is the exact value (yv == xv: beta 1)
                est.update(mean=mu, sem=np.zeros_like(mu), beta=np.ones_like(mu), rho=np.ones_like(mu))
            if sq:
                est = _rms_of(est)
            method = "exact (linear car)" if x is None else "control variate"
        with np.errstate(divide="ignore", invalid="ignore"):
            red = np.where(est["sem"] > 0, (est["plain_sem"] / est["sem"]) ** 2, np.inf)
        out[name] = dict(est, method=method, reduction=np.where(method == "plain", 1.0, red))
    return out


# --------------------------------------------------------------------------------------
# The companion


_DAMPERS = ("damper_front", "damper_rear", "damper")


def _dampers(car) -> dict[str, AbstractDamper]:
    return {n: getattr(car, n) for n in _DAMPERS if hasattr(car, n)}


_TYRE_NONLINEAR = ("tyre_quadratic", "tyre_cubic")
_SUSPENSION = ("friction", "stops", "tyre_table")
_AXLES = ("_front", "_rear", "")


def _suspension_fields(car) -> list[str]:
    """The nonlinear suspension leaves ``car`` has (progressive tyre, tyre table, friction,
    stops; ``docs/suspension.md``): field names whose value is not None."""
    return [n + a for n in _TYRE_NONLINEAR + _SUSPENSION for a in _AXLES if getattr(car, n + a, None) is not None]


def has_linear_dampers(car) -> bool:
    """All dampers of ``car`` are linear (its companion needs no c_eq, no pilot)."""
    return all(d.is_linear for d in _dampers(car).values())


def is_linear_car(car) -> bool:
    """All dampers of ``car`` are linear and it has no friction, stops or progressive tyre (the
    car is its own exact companion; tyre damping is linear)."""
    return has_linear_dampers(car) and not _suspension_fields(car)


def linear_suspension(car):
    """``car`` with its friction, stops and progressive tyre switched off but kept as leaves
    (same pytree structure: it stacks with ``car`` in one ``simulate`` call): friction force 0,
    stop rates 0, k_2 = k_3 = 0, a tyre table replaced by the line k_t d on its own deflection
    points. Its motion is that of ``without_suspension(car)``."""
    out = {}
    for name in _suspension_fields(car):
        leaf = getattr(car, name)
        if name.startswith("friction"):  # keeps v_s > 0: F = 0 tanh(v / v_s) = 0
            out[name] = dataclasses.replace(leaf, force=jnp.zeros_like(leaf.force))
        elif name.startswith("stops"):
            out[name] = jax.tree.map(jnp.zeros_like, leaf)
        elif name.startswith("tyre_table"):
            out[name] = leaf.linear(getattr(car, name.replace("tyre_table", "tyre_rate")))
        else:
            out[name] = jnp.zeros_like(leaf)
    return dataclasses.replace(car, **out)


def without_suspension(car):
    """``car`` without friction, stops and progressive tyre (the fields None): the linear car
    the spectral engine takes (tyre damping, linear, is kept)."""
    return dataclasses.replace(car, **{n: None for n in _suspension_fields(car)})


def check_companion_possible(car) -> None:
    """InputError when no companion can be built for ``car`` (a damper other than table,
    generator or linear)."""
    for name, d in _dampers(car).items():
        if not isinstance(d, (TableDamper, GeneratorDamper, LinearDamper)):
            raise InputError(f"control_variate: vehicle.{name} is a {type(d).__name__}; the linear companion is "
                             "built for table, generator and linear dampers only (use control_variate=None)")


def load_fractions(car) -> np.ndarray:
    """The electrical share of the damper power per corner (FL FR RL RR, or Q): what the
    exact ``power_electrical_W`` of a generator companion is, times its mean power (the
    spectral engine's ``LinearDamper`` is passive)."""
    lf = {n: float(np.asarray(d.load_fraction())) for n, d in _dampers(car).items()}
    if isinstance(car, QuarterCar):
        return np.array([lf["damper"]])
    return np.array([lf["damper_front"]] * 2 + [lf["damper_rear"]] * 2)


def companion(car, coefficients: dict[str, float]):
    """(simulated, exact): the linear companion of ``car`` with ``coefficients`` {damper
    field: c_eq N s/m}: ``simulated`` has each table damper replaced by the line c_eq v on the
    table's velocity points (the pytree structure and leaf shapes of ``car``, so the two stack
    as parameter sets of one ``simulate`` call); ``exact`` has ``LinearDamper(c_eq)`` (what the
    spectral engine takes). A generator damper becomes the same generator without inductance
    (F = c v exactly: its eq. (1) with L = 0), Kt scaled to c = c_eq, same load fraction; with a
    rotor inertia also with efficiency 1 (the direction-dependent transmission off: F = c v + b a,
    exactly ``LinearDamper(c, inerter=b)``). A generator's load becomes its resistive limit
    (``AbstractLoad.resistive_limit``: the same kind of load, so the same pytree structure, that
    is the resistor R_e: a bridge with V = V_d = 0, which stores nothing, a converter of
    efficiency 1), Kt scaled so that its low-speed coefficient is c_eq; its exact electrical
    power is then its load fraction times its mean power (0 for the bridge: no variance
    reduction on that metric). Linear dampers are kept. Friction, stops and a progressive tyre
    are switched off (``linear_suspension``: zero force, same leaves; ``exact`` without them);
    tyre damping, linear, is kept."""
    sim, exact = {}, {}
    for name, d in _dampers(car).items():
        if isinstance(d, TableDamper):
            c = float(coefficients[name])
            v = np.asarray(d.velocity, float)
            sim[name] = TableDamper(v, c * v)
            exact[name] = LinearDamper(c)
        elif isinstance(d, GeneratorDamper):
            c = float(coefficients[name])
            if jax.tree.leaves(d.load):  # the load at its resistive limit (same structure: stacks with the car)
                d = eqx.tree_at(lambda g: g.load, d, d.load.resistive_limit())
            if d.rotor_inertia is None:
                kt = d.torque_constant * (c / d.low_speed_coefficient)
                sim[name] = eqx.tree_at(lambda g: (g.torque_constant, g.inductance), d, (kt, jnp.zeros_like(d.inductance)))
                exact[name] = LinearDamper(c)
            else:  # efficiency 1 as well: no direction switch, F = c v + b a exactly (b the rotor's inertance)
                kt = d.torque_constant * (c / (d.low_speed_coefficient * d.efficiency))
                sim[name] = eqx.tree_at(lambda g: (g.torque_constant, g.inductance, g.efficiency), d,
                                        (kt, jnp.zeros_like(d.inductance), jnp.ones_like(d.efficiency)))
                exact[name] = LinearDamper(c, inerter=sim[name].inertance())
        else:
            sim[name] = exact[name] = d
    return linear_suspension(dataclasses.replace(car, **sim)), without_suspension(dataclasses.replace(car, **exact))


def equivalent_coefficients(car, power_mean, vd_rms, failed) -> dict[str, float]:
    """c_eq = E[F v] / E[v^2] per axle (N s/m) from a run of ``car``: ``power_mean`` and
    ``vd_rms`` (n_seeds, corners) are its per-seed mean damper power and RMS damper velocity
    (ratio of the sums over the seeds that did not fail and the corners of the axle)."""
    ok = ~np.asarray(failed, bool)
    p, v2 = np.asarray(power_mean, float)[ok], np.asarray(vd_rms, float)[ok] ** 2
    if isinstance(car, QuarterCar):
        return {"damper": float(p.sum() / v2.sum())}
    axles = {"damper_front": [0, 1], "damper_rear": [2, 3]}  # corners FL FR RL RR
    return {n: float(p[:, c].sum() / v2[:, c].sum()) for n, c in axles.items()}


class AbstractControlVariate(abc.ABC):
    """How ``simulate`` builds the linear companion of a control-variate estimate."""

    @abc.abstractmethod
    def coefficients(self, car, pilot) -> dict[str, float]:
        """{damper field: c N s/m} of the companion of ``car``; ``pilot(seeds)`` runs the
        nonlinear car alone on other seeds (the ``simulate`` result) when needed."""


@typing.final
@dataclasses.dataclass(frozen=True)
class EquivalentLinear(AbstractControlVariate):
    """Statistical linearisation at the operating point: c_eq = E[F v] / E[v^2] per axle from
    a pilot run of ``pilot_seeds`` seeds (the estimate's duration and settings) on the last seed
    ids of the range (``pilot_ids``), so the companion does not depend on the estimate's seeds
    (nor on a later block's, ``target_sem``)."""

    pilot_seeds: int = 8

    def __post_init__(self):
        check_int("pilot_seeds", self.pilot_seeds, lo=1, hi=4096)

    def coefficients(self, car, pilot) -> dict[str, float]:
        res = pilot(self.pilot_seeds)
        return equivalent_coefficients(car, res.metrics["power_mean_W"], res.metrics["damper_velocity_rms_m_s"],
                                       res.failed)


@typing.final
@dataclasses.dataclass(frozen=True)
class FixedLinear(AbstractControlVariate):
    """A companion with given damping coefficients (N s/m at the damper): ``front`` and
    ``rear`` (full car) or ``front`` alone (quarter car). No pilot run."""

    front: float
    rear: float | None = None

    def coefficients(self, car, pilot) -> dict[str, float]:
        if isinstance(car, QuarterCar):
            return {"damper": float(self.front)}
        return {"damper_front": float(self.front), "damper_rear": float(self.front if self.rear is None else self.rear)}


DEFAULT_MIN_SEEDS = 8
"""``simulate``'s default (``control_variate=None``) turns the control variate on from this
many seeds per parameter set: with fewer the regression interval under-covers (its t on n - 2
degrees of freedom and a beta fitted on the same few seeds; docs/control_variate.md)."""


def default_off_reason(vehicle, n_seeds: int, spec, record: bool) -> str | None:
    """Why ``simulate``'s default leaves the control variate off for a request (None: it applies:
    basic comfort, the default road, no record, at least ``DEFAULT_MIN_SEEDS`` seeds, a companion
    for every damper (``check_companion_possible``) and no controlled load: the companion of a
    control law, the generator at a fixed load, correlates little with it (rho 0.03 measured for
    a skyhook quarter car), so there it would cost without reducing the variance)."""
    if record:
        return "record=True"
    if spec.full_comfort:
        return "comfort='full' or seats (the control variate gives the basic metrics)"
    if not spec.plain_road:
        return "a coherent road, events or waviness != 2 (no exact stationary companion)"
    if n_seeds < DEFAULT_MIN_SEEDS:
        return f"{n_seeds} seeds, fewer than {DEFAULT_MIN_SEEDS}"
    for car in vehicle if isinstance(vehicle, (list, tuple)) else [vehicle]:
        try:
            check_companion_possible(car)
        except InputError as e:
            return str(e).removeprefix("control_variate: ").split(";")[0]
        for name, d in _dampers(car).items():
            if is_controlled(d):  # the companion (the generator at a fixed load) barely correlates with a control law
                return f"vehicle.{name} is controlled ({type(d.load).__name__}: no equivalent linear companion)"
    return None


def as_control_variate(value) -> AbstractControlVariate | None:
    """``simulate``'s ``control_variate`` argument as a strategy (None, the default, is decided
    per request by ``default_off_reason``): False: plain Monte Carlo; True:
    ``EquivalentLinear()``; a strategy as it is."""
    if value is None or value is False:
        return None
    if value is True:
        return EquivalentLinear()
    if isinstance(value, AbstractControlVariate):
        return value
    raise InputError(f"control_variate must be True, False, None or a control-variate strategy "
                     f"(EquivalentLinear, FixedLinear); got {value!r}")


# --------------------------------------------------------------------------------------
# The whole estimate (host level): used by ``simulate(..., control_variate=...)``


@dataclasses.dataclass
class ControlVariateEstimate:
    """Per metric the plain and the control-variate estimates over the seeds of a run.

    ``estimates[name]``: ``method`` ("control variate", "exact (linear car)" or "plain": no
    exact companion mean), arrays (..., points) ``mean``, ``sem``, ``plain_mean``,
    ``plain_sem``, ``beta``, ``rho``, ``reduction`` (plain_sem^2 / sem^2: the variance
    reduction factor, at equal seeds), ``n``, ``dof``. RMS metrics: sqrt of the mean square,
    plain and CV alike (delta-method errors). ``coefficients``: the companion's damping
    coefficients (None for a linear car); ``companion``: how it was built.
    """

    estimates: dict
    corners: tuple[str, ...]
    coefficients: list | dict | None
    companion: str
    companion_metrics: dict | None = None
    """The companion's per-seed metrics (the layout of ``SimResult.metrics``; None when the car
    is its own companion)."""
    exact: dict | None = None
    """The companion's exact means (..., points), spectral metric names."""

    def points(self, name: str) -> tuple[str, ...]:
        if name == "awz_m_s2" and len(self.corners) > 1:
            return ("CoG",) + self.corners
        return self.corners

    def mean(self, name: str) -> np.ndarray:
        return self.estimates[name]["mean"]

    def sem(self, name: str) -> np.ndarray:
        return self.estimates[name]["sem"]

    def __getitem__(self, i) -> "ControlVariateEstimate":
        est = {k: {f: (v if f == "method" else np.asarray(v)[i]) for f, v in e.items()} for k, e in self.estimates.items()}
        coeff = None if self.coefficients is None else self.coefficients[i]
        pick = lambda d: None if d is None else {k: np.asarray(v)[i] for k, v in d.items()}  # noqa: E731
        return ControlVariateEstimate(est, self.corners, coeff, self.companion, pick(self.companion_metrics),
                                      pick(self.exact))

    def summary(self) -> dict:
        """``{"companion", "coefficients", "metrics": {name: {"method", point: {...}}}}`` for
        one parameter set, JSON-ready."""
        fields = ("mean", "sem", "plain_mean", "plain_sem", "beta", "rho", "reduction")
        metrics = {}
        for name, e in self.estimates.items():
            if np.ndim(e["mean"]) != 1:
                raise ValueError("summary() is for a single parameter set; index the estimate first")
            per = {p: {f: float(np.asarray(e[f])[j]) for f in fields} for j, p in enumerate(self.points(name))}
            metrics[name] = {"method": e["method"], **per}
        return {"companion": self.companion, "coefficients": self.coefficients, "metrics": metrics}


def pool_estimates(parts: list[ControlVariateEstimate], metrics: dict, failed) -> ControlVariateEstimate:
    """The estimate over the seeds of several runs with one companion (the same coefficients):
    ``metrics`` and ``failed`` are the car's, pooled along the seeds (axis -2 / -1)."""
    first = parts[0]
    x = None if first.companion_metrics is None else {
        k: np.concatenate([p.companion_metrics[k] for p in parts], axis=-2) for k in first.companion_metrics}
    fail = np.asarray(failed, bool)
    if x is not None:  # a seed whose companion failed is left out too (as in a single run)
        fail = fail | np.concatenate([~np.all(np.isfinite(p.companion_metrics["power_mean_W"]), axis=-1) for p in parts],
                                     axis=-1)
    return dataclasses.replace(first, estimates=estimate_metrics(metrics, x, first.exact, fail), companion_metrics=x)


def exact_metrics(car, speed, gd, spec) -> dict:
    """The exact (spectral, float64) metrics of the linear ``car`` under ``spec``'s road and Wk:
    ``speed`` (m/s) and ``gd`` (m^3) scalars, or equal-length 1-D arrays (one vectorised call;
    a leading axis on every metric)."""
    with jax.enable_x64(True):
        car = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), car)
        u, g = jnp.asarray(speed, jnp.float64), jnp.asarray(gd, jnp.float64)
        out = _spectral_f64(car, u, g, spec.road_cutoff, wk=spec.wk, envelope=spec.envelope)
        return {k: np.asarray(v, float) for k, v in out.items()}


@functools.partial(jax.jit, static_argnames=("wk", "envelope"))
def _spectral_f64(car, u, gd, cutoff, wk, envelope):
    one = lambda a, b: spectral_metrics(car, a, b, wk=wk, cutoff=cutoff, envelope=envelope, dtype=jnp.float64)  # noqa: E731
    return one(u, gd) if u.ndim == 0 else jax.vmap(one)(u, gd)


def pilot_ids(ids, k: int) -> np.ndarray:
    """k seed ids for a pilot run, disjoint from ``ids``: the last ids of the range (2^32 - k ..
    2^32 - 1), so also from any later block of seeds counted up from the estimate's
    (``target_sem``); below the estimate's lowest id if it reaches up there."""
    lo = MAX_SEED - k
    if np.max(ids) >= lo:
        lo = max(int(np.min(ids)) - k, 0)
    return np.arange(lo, lo + k)


def run_with_control_variate(strategy: AbstractControlVariate, run, vehicle, speed, gd, ids, spec, coefficients=None):
    """The control-variate estimate of a ``simulate`` request. ``run(vehicle, speed, gd,
    seeds, spec)`` is the plain ``simulate``. Returns (the nonlinear car's ``SimResult`` of the
    request's parameter sets, its ``ControlVariateEstimate``). ``coefficients``: those of an
    earlier estimate (its ``coefficients``) to use instead of the strategy's (no pilot run).

    Without contact loss the car and its companion are two parameter sets of one call (one
    compiled batch); with contact loss (``RunSpec.contact_loss`` is run-wide) the companion,
    which must keep its linear tyre, runs in a second call with ``contact_loss=False`` on the
    same seed ids (the same road noise: a seed's road does not depend on the call)."""
    listed = isinstance(vehicle, (list, tuple))
    speed, gd = np.asarray(speed, float), np.asarray(gd, float)
    p = len(vehicle) if listed else (max(speed.size, gd.size) if (speed.ndim or gd.ndim) else None)
    cars = list(vehicle) if listed else [vehicle] * (p or 1)
    n_sets = len(cars)
    u = np.broadcast_to(speed, (n_sets,)) if p else speed.reshape(1)
    g = np.broadcast_to(gd, (n_sets,)) if p else gd.reshape(1)
    for car in cars:
        check_companion_possible(car)
    single = p is None

    def one(est):
        return {k: {f: (v if f == "method" else np.asarray(v)[0]) for f, v in e.items()} for k, e in est.items()}

    if not spec.contact_loss and all(is_linear_car(c) for c in cars):  # its own companion: one run, exact
        res = run(vehicle, speed, gd, ids, spec)
        exact = [exact_metrics(c, float(u[i]), float(g[i]), spec) for i, c in enumerate(cars)]
        exact = {k: np.stack([e[k] for e in exact]) for k in exact[0]}
        metrics, failed = (res.metrics, res.failed) if not single else (
            {k: v[None] for k, v in res.metrics.items()}, res.failed[None])
        est = estimate_metrics(metrics, None, exact, failed)
        return res, ControlVariateEstimate(one(est) if single else est, res.corners, None,
                                           "the car itself (linear: exact, sem 0)", None,
                                           {k: v[0] for k, v in exact.items()} if single else exact)
    given = [coefficients] if isinstance(coefficients, dict) else coefficients
    coeffs, sims, exacts = [], [], []
    for i, car in enumerate(cars):
        if has_linear_dampers(car):  # the companion: the car with a linear tyre, no friction or stops
            c = {}
        elif given is not None:
            c = dict(given[i])
        else:
            c = strategy.coefficients(car, lambda k, car=car, i=i: run(car, float(u[i]), float(g[i]), pilot_ids(ids, k),
                                                                        spec))
        sim, ex = companion(car, c)
        coeffs.append(c)
        sims.append(sim)
        exacts.append(exact_metrics(ex, float(u[i]), float(g[i]), spec))
        exacts[-1]["power_electrical_W"] = load_fractions(sim) * exacts[-1]["power_mean_W"]
    if spec.contact_loss:
        res = run(cars, u, g, ids, spec)
        comp = run(sims, u, g, ids, dataclasses.replace(spec, contact_loss=False))
        y, x, failed = res.metrics, comp.metrics, res.failed | comp.failed
    else:
        ids2 = np.concatenate([ids, ids]) if np.ndim(ids) == 2 else ids
        both = run(cars + sims, np.concatenate([u, u]), np.concatenate([g, g]), ids2, spec)
        sets = slice(0, n_sets)
        y = {k: v[sets] for k, v in both.metrics.items()}
        x = {k: v[n_sets:] for k, v in both.metrics.items()}
        failed = both.failed[sets] | both.failed[n_sets:]
        res = both[sets]
    exact = {k: np.stack([e[k] for e in exacts]) for k in exacts[0]}
    est = estimate_metrics(y, x, exact, failed)
    res = dataclasses.replace(res, inputs=dict(res.inputs, speed_m_s=speed.tolist(), gd_m3=gd.tolist()))
    if single:
        res, est, coeffs = res[0], one(est), coeffs[0]
        x, exact = {k: v[0] for k, v in x.items()}, {k: v[0] for k, v in exact.items()}
    how = ("dampers replaced by linear ones (a table by c_eq v, a generator by itself without inductance)"
           + (", friction, stops and progressive tyres off" if any(_suspension_fields(c) for c in cars) else "")
           + (", run without contact loss" if spec.contact_loss else ""))
    return res, ControlVariateEstimate(est, res.corners, coeffs, f"{type(strategy).__name__}: {how}, same seeds", x,
                                       exact)
