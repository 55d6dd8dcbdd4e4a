"""Stage ``static`` (the report's Fig. 12): the static check (both left wheels raised) and the
static corner loads and deflections."""

from __future__ import annotations

from .._constants import GRAVITY
from .._quotes import FIG12_HEAVE_M, FIG12_LIFT_M, TABLE1_CAR_MASS_KG, TABLE1_PASSENGER_MASS_KG, TABLE1_PASSENGERS
from ._stages import Context, Entry, write_table


def static_args(ctx: Context) -> dict:
    return dict(vehicle=ctx.vehicle_signature(), lift_left_m=FIG12_LIFT_M)


def static_run(ctx: Context) -> list[Entry]:
    import jax
    import numpy as np

    from ..plots import dress, save_figure, subplots
    from ..vehicle import corner_model, static_equilibrium

    car = ctx.vehicle
    lift = FIG12_LIFT_M
    with jax.enable_x64(True):
        zg = np.array([lift, 0.0, lift, 0.0])  # FL, FR, RL, RR: both left wheels raised
        q = np.asarray(static_equilibrium(car, zg), dtype=float)[:, 0]
        m = corner_model(car, jax.numpy.float64)
        load, m_u, k_w, k_t, mr = (np.asarray(getattr(m, k), dtype=float)[:, 0]
                                   for k in ("static_load", "unsprung_mass", "wheel_rate", "tyre_rate", "motion_ratio"))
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
    t1 = write_table(out, "static_corners", ["corner", "static_tyre_load_N", "sprung_share_N", "unsprung_weight_N",
                                             "spring_compression_at_wheel_mm", "spring_compression_at_damper_mm",
                                             "tyre_compression_mm"], rows, dict(gravity_m_s2=GRAVITY))
    dofs = ["heave_m", "pitch_rad", "roll_rad"] + [f"wheel_{c}_m" for c in corners]
    expected = [heave_expected, 0.0, roll_expected] + list(zg)
    t2 = write_table(out, "fig12_check", ["dof", "expected", "ehsa_jax", "difference"],
                     [[d, e, float(v), float(v) - e] for d, e, v in zip(dofs, expected, q)],
                     dict(input=f"both left wheels raised {lift:g} m (FL, RL), static equilibrium"))
    fig, (a1, a2) = subplots(1, 2, figsize=(10.0, 4.2))
    x = np.arange(len(corners))
    a1.bar(x, sprung, label="sprung share")
    a1.bar(x, m_u * GRAVITY, bottom=sprung, label="unsprung weight")
    a2.bar(x - 0.2, 1e3 * susp, width=0.4, label="suspension spring (at the wheel)")
    a2.bar(x + 0.2, 1e3 * tyre, width=0.4, label="tyre")
    for ax in (a1, a2):
        ax.set_xticks(x, corners)
    dress(a1, "corner", "static tyre load W_i (N)", "static corner loads", grid=0.3, which="major", axis="y")
    dress(a2, "corner", "static compression (mm)", grid=0.3, which="major", axis="y")
    a2.set_title(f"static compression; Fig. 12 check (left wheels +{lift:g} m):\nheave {q[0]:.4g} m, "
                 f"roll {q[2]:.4g} rad, pitch {abs(q[1]):.2g} rad", fontsize=10)
    files = ctx.files(save_figure(fig, out / "static.png"), *t2, *t1)
    mass = TABLE1_CAR_MASS_KG + TABLE1_PASSENGERS * TABLE1_PASSENGER_MASS_KG
    total_report = mass * GRAVITY
    wheel_err = float(np.max(np.abs(q[3:] - zg)))
    return [
        Entry(f"Fig. 12: body heave, both left wheels raised {lift:g} m", FIG12_HEAVE_M, float(q[0]),
              "" if abs(q[0] - FIG12_HEAVE_M) < 1e-9 else
              f"this vehicle's track is not symmetric: {lift:g} L_R/(L_L+L_R) = {heave_expected:.4g} m", "m", files=files),
        Entry("Fig. 12: body roll, same input", None, float(q[2]),
              f"the report states the heave only; geometry gives {lift:g} m/(L_L+L_R) = {roll_expected:.4g} rad", "rad",
              files=files),
        Entry("Fig. 12: body pitch, same input", None, float(q[1]),
              "the report states the heave only; expected 0", "rad", files=files),
        Entry("Fig. 12: largest |wheel height - road input|", 0.0, wheel_err, "", "m", files=files),
        Entry(f"total static tyre load (Table 1: {TABLE1_CAR_MASS_KG:g} kg car + {TABLE1_PASSENGERS} x "
              f"{TABLE1_PASSENGER_MASS_KG:g} kg)", total_report, float(np.sum(load)),
              "" if abs(np.sum(load) / total_report - 1) < 1e-3 else "the vehicle's masses differ from Table 1", "N",
              files=files),
        Entry("front / rear axle share of the static load", None,
              f"{100 * (load[0] + load[1]) / load.sum():.1f} % / {100 * (load[2] + load[3]) / load.sum():.1f} %",
              "not in the report; from the CoG position (Table 1)", files=files),
    ]
