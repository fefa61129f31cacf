"""The scans of docs/afrl_calibration.md, steps 2 and 3.

Usage: ``python scripts/afrl_candidates.py`` (prints both Markdown tables).

- Step 2 (inflator): the presets' mass-flow curve scaled and its 25 ms value changed, ``afrl-baseline``:
  free-bag peak volume, wall force peak and its time, the sphere's contact, peak and rebound.
- Step 3 (candidates): each row adds one library effect at one value to ``afrl-baseline`` and simulates the
  sphere (rebound, contact, peak), the wall (peak force and its time) and the softer/stiffer fabric of the
  report's elasticity study (rebound at E 0.5e8 and 1.3e8 Pa: the report has the softer fabric rebound
  faster).
"""

from __future__ import annotations

import numpy as np

from correlate.sim import Model, simulate

CANDIDATES = [
    ("none (afrl-baseline)", None, {}),
    ("fabric_mass k = 3", "fabric_mass", {"k": 3.0}),
    ("heat_loss h = 100 W/m^2/K", "heat_loss", {"h": 100.0}),
    ("porosity_leak area_fraction = 1e-3", "porosity_leak", {"area_fraction": 1e-3}),
    ("porosity_leak area_fraction = 5e-4", "porosity_leak", {"area_fraction": 5e-4}),
    ("structural_damping c_skin = 1500 Pa s/m", "structural_damping", {"zeta": 0.0, "c_skin": 1500.0}),
    ("fabric_damping beta = 0.5 s", "fabric_damping", {"beta": 0.5}),
]


def row(label: str, effect: str | None, params: dict) -> str:
    """One Markdown row for the model afrl-baseline + effect(params)."""
    model = Model.named("afrl-baseline")
    if effect is not None:
        model = (
            model.with_params(**{f"{effect}.{k}": v for k, v in params.items()})
            if model.has(effect)
            else model.with_effect(effect, **params)
        )
    s = simulate("afrl-sphere", model).meta["features"]
    fw = simulate("afrl-wall", model)["force_wall"]
    soft, stiff = (
        simulate("afrl-sphere", model, overrides={"config.bags.airbag.fabric.E": e}).meta["features"][
            "rebound_velocity_m_s"
        ]
        for e in (0.5e8, 1.3e8)
    )
    return (
        f"| {label} | {s['rebound_velocity_m_s']:.2f} m/s | {1e3 * s['contact_time_s']:.1f} ms | "
        f"{s['peak_accel_sphere_x_g']:.1f} g | {fw.values.max():.0f} N at {1e3 * fw.time[np.argmax(fw.values)]:.1f} ms | "
        f"{soft:.2f} / {stiff:.2f} m/s |"
    )


#: the presets' inflator curve before issue 17 (52 g), at 0, 2, 8, 15, 25, 40 ms [kg/s]
OLD_FLOW = (0.0, 1.5, 2.6, 2.0, 1.0, 0.0)
INFLATORS = [(1.0, 1.0), (0.75, 1.0), (0.85, 1.0), (0.85, 0.6), (0.85, 0.7)]


def inflator_row(scale: float, tail: float) -> str:
    """One Markdown row: the old curve times ``scale``, its 25 ms value ``tail`` [kg/s] before scaling."""
    flow = [round(scale * q, 4) for q in OLD_FLOW]
    flow[4] = round(scale * tail, 4)
    over = {"config.inflators.inflator.mass_flow": flow}
    v = simulate("afrl-inflation", "afrl-baseline", overrides=over).meta["features"]["volume1_peak_L"]
    fw = simulate("afrl-wall", "afrl-baseline", overrides=over)["force_wall"]
    s = simulate("afrl-sphere", "afrl-baseline", overrides=over).meta["features"]
    return (
        f"| {scale}, {tail} kg/s | {v:.1f} L | {fw.values.max():.0f} N at {1e3 * fw.time[np.argmax(fw.values)]:.1f} ms | "
        f"{1e3 * s['contact_time_s']:.1f} ms / {s['peak_accel_sphere_x_g']:.1f} g / {s['rebound_velocity_m_s']:.2f} m/s |"
    )


if __name__ == "__main__":
    print("| mass-flow scale, 25 ms value | free-bag peak volume | wall peak | sphere contact / peak / rebound |")
    print("|---|---|---|---|")
    for c in INFLATORS:
        print(inflator_row(*c), flush=True)
    print()
    print("| added to afrl-baseline | sphere rebound | contact | peak | wall peak | rebound soft / stiff fabric |")
    print("|---|---|---|---|---|---|")
    for c in CANDIDATES:
        print(row(*c), flush=True)
