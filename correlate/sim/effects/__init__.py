"""The effect library and the named models.

Built-in effects (each in the module named after its physics):

- ``heat_loss`` (thermal), ``porosity_leak`` (leakage),
- ``fabric_elasticity``, ``fabric_mass``, ``skin_compliance`` (fabric),
- ``structural_damping`` (damping),
- ``gas_inertia``, ``pressure_dependent_cd`` (gas_dynamics),
- ``ground_friction`` (friction),
- ``merged_lobe_patch`` (contact_patch).
"""

from . import contact_patch, damping, fabric, friction, gas_dynamics, leakage, thermal  # noqa: F401  (register)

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
        "the AFRL report's control-volume model: adiabatic Wang-Nefske gas, elastic fabric of given mass",
        [("fabric_elasticity", {}), ("fabric_mass", {})],
    ),
}
