"""What each missing effect does and how it shows, written for an engineer.

Drawn from docs/physics.md sec. 3 (signatures of effects a reduced-order airbag
model commonly misses) and docs/diagnosis.md ("Separating look-alikes").
"""

from __future__ import annotations

#: effect -> (what it does, signature in test minus model)
SIGNATURES: dict[str, tuple[str, str]] = {
    "heat_loss": (
        "heat flows from the hot compressed gas into the fabric: it removes energy, not mass",
        "rebound too high in the model; p-V hysteresis; after separation the measured pressure relaxes "
        "to a plateau below the model; measured gas temperature below the isentropic line",
    ),
    "porosity_leak": (
        "gas leaks through the fabric and seams at a rate ~ sqrt(p - p_amb): it removes mass",
        "measured pressure keeps decaying toward ambient with no plateau; later bounces softer",
    ),
    "vent_discharge": (
        "the vent's effective discharge area Cd*A differs (one parameter: Cd and A enter as a product)",
        "the error starts only after the vent opens; phase lag between impacted and side bags",
    ),
    "pressure_dependent_cd": (
        "the vent discharge coefficient changes with the pressure ratio",
        "vent flow wrong mainly at peak pressure; error confined to the venting window",
    ),
    "fabric_elasticity": (
        "the fabric stretches, so the bag volume grows with pressure: conservative",
        "measured pressure peak lower and later; longer stroke; little change in rebound",
    ),
    "skin_compliance": (
        "compliant skin at the tendon junctions acts in series with the tendons",
        "model tendon peaks far too high (the seed paper's 200 %), too much ringing",
    ),
    "structural_damping": (
        "the bag structure and fabric dissipate energy in proportion to the stroke rate",
        "rebound too high in the model; the force pulse decays faster than the model on unloading",
    ),
    "fabric_mass": (
        "the fabric on the contact side is arrested inelastically at contact",
        "early force spike missed; the payload's velocity drops across the contact instant (an "
        "impulse, seen in the accelerometer integrated over the first milliseconds and against the "
        "light-gate speed); rebound too high in the model",
    ),
    "fold_resistance": (
        "the folds of a packed bag hold its front back until the gas breaks them open (a deploying bag only)",
        "measured pressure peaks early (the folded pack) and the model's later; the model's front and volume "
        "run ahead of the test during the first milliseconds",
    ),
    "wall_patch": (
        "an unfolding front reaches a wall with a small patch that spreads along it",
        "model wall force rises too fast and too high at first contact; the measured force builds over "
        "milliseconds and may drop as the bag moves along the wall",
    ),
    "fabric_damping": (
        "the fabric stretched over an impactor dissipates energy (damping of the fabric material)",
        "rebound too high in the model only where the fabric wraps the impactor; the stiffer the fabric, "
        "the larger the loss; wall forces unchanged",
    ),
    "gas_inertia": (
        "the gas is not at uniform pressure: pressure waves travel at the speed of sound",
        "early pressure spike and oscillation near c/(2L); the transducer location matters; the "
        "measured pressure lags the model's",
    ),
    "merged_lobe_patch": (
        "the bag's lobes are merged: its patch on the impact surface grows more slowly with the stroke than the "
        "sum of its spheres' caps",
        "measured stroke longer and impacted-bag pressure higher than the model's at about the same peak acceleration",
    ),
    "ground_friction": (
        "friction at the ground splits the impact energy into sliding and spin",
        "horizontal exit velocity and spin wrong; the normal pulse barely changes",
    ),
    "added_mass": (
        "ambient air moves with the bodies (added mass, drag)",
        "all forces offset; rebound too high at 1 atm; the peak force grows",
    ),
    # instrument candidates: what the sensor, not the physics, does
    "sensor_lag": (
        "the sensor lags the quantity it measures (a thermocouple in the gas, a first-order time constant)",
        "the measured signal is smoothed and late against the model: peaks lower and later, the same "
        "end value; the other channels are unaffected",
    ),
    "sensor_offset": (
        "the transducer reads with a constant offset",
        "the same difference before contact, during the impact and after: a constant shift of one "
        "channel, the other channels unaffected",
    ),
}

#: frozenset of two effects -> which measurement or test separates them
SEPARATIONS: dict[frozenset, str] = {
    frozenset(
        {"heat_loss", "porosity_leak"}
    ): "measure the gas temperature with the pressure: the apparent gas mass p V / (R T) falls only with leakage; "
    "record longer after separation (heat loss settles to a plateau, leakage keeps decaying while p > p_amb); "
    "pool runs with different drop heights",
    frozenset(
        {"vent_discharge", "porosity_leak"}
    ): "look at the window before the vent opens: a vent error is confined to the time after opening, leakage is "
    "not; a sealed-vent run isolates leakage",
    frozenset(
        {"pressure_dependent_cd", "porosity_leak"}
    ): "compare the window before the vent opens and after it closes: only leakage acts there",
    frozenset(
        {"fabric_elasticity", "structural_damping"}
    ): "elasticity shifts the pressure peak later with little loss of rebound; damping lowers the rebound: "
    "measure rebound velocity with a light gate",
    frozenset(
        {"heat_loss", "structural_damping"}
    ): "measure gas temperature (only heat loss cools the gas below the isentropic line) and the pressure after "
    "separation (damping leaves it untouched)",
    frozenset(
        {"fabric_mass", "structural_damping"}
    ): "look at the contact instant: only an inelastic arrest of the fabric changes the velocity across it "
    "(integrate the accelerometer over the first milliseconds from the free-fall record, or compare with the "
    "light-gate speed) and gives an early force spike; damping acts in proportion to the stroke rate",
    frozenset(
        {"fabric_elasticity", "added_mass"}
    ): "drop at two ambient pressures: added mass scales with air density, elasticity does not",
    frozenset(
        {"gas_inertia", "fabric_elasticity"}
    ): "move the pressure transducer or add a second one: wave effects depend on location, elasticity does not",
}

GENERIC_SEPARATION = (
    "a test that excites the two differently: another drop height or inflation pressure, a "
    "channel that sees only one of them (gas temperature, a second pressure transducer), or a "
    "longer record after separation"
)


def base_effect(name: str) -> str:
    """Library effect name without a variant suffix (``"heat_loss#2"`` -> ``"heat_loss"``)."""
    return name.split("#")[0].split(":")[0]


def signature(name: str) -> tuple[str, str]:
    return SIGNATURES.get(base_effect(name), (f"effect {name!r}", "no recorded signature"))


def separation(a: str, b: str) -> str:
    """Which measurement or test would separate effect ``a`` from effect ``b``."""
    return SEPARATIONS.get(frozenset({base_effect(a), base_effect(b)}), GENERIC_SEPARATION)
