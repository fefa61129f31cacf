"""The effect library and the named models.

Built-in effects (each in the module named after its physics):

- ``heat_loss`` (thermal), ``porosity_leak`` (leakage),
- ``fabric_elasticity``, ``fabric_mass``, ``skin_compliance``, ``fabric_damping`` (fabric),
- ``structural_damping`` (damping),
- ``gas_inertia``, ``pressure_dependent_cd`` (gas_dynamics),
- ``ground_friction`` (friction),
- ``fold_resistance``, ``wall_patch`` (deployment),
- ``merged_lobe_patch`` (contact_patch).
"""

from . import contact_patch, damping, deployment, fabric, friction, gas_dynamics, leakage, thermal  # noqa: F401  (register)

#: name -> (description, [(effect, params), ...])
NAMED_MODELS = {
    "core": ("core equations only: adiabatic chambers, rigid tendons, no losses", []),
    "pathfinder-baseline": (
        "the JPL paper's own model: adiabatic gas, rigid tendons with EA, no skin compliance, frictional ground "
        "reaction, and the 'assumed values for damping, internal in the system' of the JPL paper sec. 5: tendon "
        "damping ratio 0.05 and skin damping 200 Pa s/m per contact area (chosen: reproduces the analysis "
        "column's restitution, 10.88/13.5 and 12.4/14.9; the seed gives no value)",
        [("ground_friction", {}), ("structural_damping", {"zeta": 0.05, "c_skin": 200.0})],
    ),
    "afrl-baseline": (
        "the AFRL report's control-volume model: adiabatic Wang-Nefske gas, elastic fabric of given mass, a folded "
        "bag that resists unfolding (fold resistance 40 kPa over 30 mm of front travel, chosen: pressure peak at "
        "9-10 ms, the report's 8-10 ms) and a contact patch that spreads along a wall in 5 ms (chosen: wall force "
        "peak at 30 ms, as in the report); docs/afrl_calibration.md",
        [
            ("fabric_elasticity", {}),
            ("fabric_mass", {}),
            ("fold_resistance", {"p_fold": 4.0e4, "s_fold": 0.03}),
            ("wall_patch", {"tau": 0.005}),
        ],
    ),
    "afrl-correlated": (
        "afrl-baseline plus the stiffness-proportional damping of the fabric wrapped over the sphere (beta 0.5 s: "
        "recalibrated on the report's values, 0.71 +- 0.24 s, then lowered within that uncertainty to keep the "
        "report's density finding, peak accelerations of 55-58 g at every density; the report damps its fabric "
        "material model); docs/afrl_calibration.md",
        [
            ("fabric_elasticity", {}),
            ("fabric_mass", {}),
            ("fold_resistance", {"p_fold": 4.0e4, "s_fold": 0.03}),
            ("wall_patch", {"tau": 0.005}),
            ("fabric_damping", {"beta": 0.5}),
        ],
    ),
}
