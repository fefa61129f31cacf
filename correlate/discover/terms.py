"""The library of candidate terms: expressions in the state of a contact or a chamber.

A :class:`Term` is a sympy expression in the *state symbols* of its balance:

=========  ======  ==========================================================
balance    symbol  meaning
=========  ======  ==========================================================
force      A       contact area of a lobe on a surface [m^2] (spherical cap)
force      h       penetration of the surface into the lobe [m]
force      hdot    penetration rate [m/s]
both       p       chamber pressure [Pa]
both       dp      gauge pressure p - p_amb [Pa]
both       dT      gas - wall temperature T - T_amb [K]
force      R       lobe radius [m]
both       dp0     initial gauge pressure p_0 - p_amb of the chamber [Pa] (configuration)
energy     T       gas temperature [K]
energy     rho     gas density [kg/m^3]
energy     A_wall  chamber wall area [m^2]
energy     V       chamber volume [m^3]
energy     u       gas speed scale |dV/dt| / V^(2/3) [m/s]
=========  ======  ==========================================================

A force term is a normal force [N] on every contact (along its normal, as the
pressure force); an energy term of kind ``"heat"`` is a heat flow [W] into the
gas; a term of kind ``"flow"`` is a mass flow [kg/s] *out* of the chamber that
carries its enthalpy (``c_p T`` out, ``c_p T_amb`` in).

:func:`default_library` builds the library from the configuration: monomials
of low order (the issue: contact area, penetration, penetration rate, p,
p - p_amb, gas-wall dT and their products).  :func:`parse_term` reads a user's
term from text; the text is checked against a grammar (numbers, the balance's
symbols, ``+ - * / **``, ``sqrt``, ``abs``, ``sign``, ``exp``, ``log``) before
sympy sees it, so a term cannot run code.
"""

from __future__ import annotations

import ast
import dataclasses
import itertools
from collections.abc import Sequence

import sympy as sp

from ..errors import SchemaError
from ..units import registry

BALANCES = ("force", "energy")
KINDS = {"force": ("force",), "energy": ("heat", "flow")}

#: symbol -> (unit, meaning, positive); the unit strings are pint-readable
SYMBOLS: dict[str, dict[str, tuple[str, str, bool]]] = {
    "force": {
        "A": ("m**2", "contact area", True),
        "h": ("m", "penetration", False),
        "hdot": ("m/s", "penetration rate", False),
        "p": ("Pa", "chamber pressure", True),
        "dp": ("Pa", "gauge pressure p - p_amb", False),
        "dT": ("K", "gas - wall temperature difference", False),
        "R": ("m", "lobe radius", True),
        "dp0": ("Pa", "initial gauge pressure p_0 - p_amb (configuration)", False),
    },
    "energy": {
        "p": ("Pa", "chamber pressure", True),
        "dp": ("Pa", "gauge pressure p - p_amb", False),
        "T": ("K", "gas temperature", True),
        "dT": ("K", "gas - wall temperature difference", False),
        "rho": ("kg/m**3", "gas density", True),
        "A_wall": ("m**2", "chamber wall area", True),
        "V": ("m**3", "chamber volume", True),
        "u": ("m/s", "gas speed scale |dV/dt| / V^(2/3)", True),
        "dp0": ("Pa", "initial gauge pressure p_0 - p_amb (configuration)", False),
    },
}
#: unit of each kind of term
KIND_UNIT = {"force": "N", "heat": "W", "flow": "kg/s"}
FUNCTIONS = {
    "sqrt": sp.sqrt,
    "abs": sp.Abs,
    "Abs": sp.Abs,
    "sign": sp.sign,
    "exp": sp.exp,
    "log": sp.log,
}  # Abs: as sympy prints it
_ALLOWED_NODES = (
    ast.Expression,
    ast.BinOp,
    ast.UnaryOp,
    ast.Call,
    ast.Name,
    ast.Constant,
    ast.Load,
    ast.Add,
    ast.Sub,
    ast.Mult,
    ast.Div,
    ast.Pow,
    ast.USub,
    ast.UAdd,
)


def symbols(balance: str) -> dict[str, sp.Symbol]:
    """The sympy symbols of a balance (positive ones declared so: ``sqrt(rho |dp|)`` stays whole)."""
    return {
        name: sp.Symbol(name, positive=True) if pos else sp.Symbol(name, real=True)
        for name, (_, _, pos) in SYMBOLS[balance].items()
    }


@dataclasses.dataclass(frozen=True)
class Term:
    """One candidate term.

    Parameters
    ----------
    expr : sympy.Expr
        The expression in the balance's symbols.
    balance : {"force", "energy"}
    kind : {"force", "heat", "flow"}
        What the term is: a contact normal force [N], a heat flow into the gas [W], a mass flow out [kg/s].
    source : str
        ``"library"`` or where a user term came from.
    """

    expr: sp.Expr
    balance: str
    kind: str
    source: str = "library"

    @property
    def text(self) -> str:
        """The expression as text (``"dp*A*h"``)."""
        return str(self.expr)

    @property
    def name(self) -> str:
        return f"{self.kind}: {self.text}"

    @property
    def free_symbols(self) -> list[str]:
        return sorted(s.name for s in self.expr.free_symbols)

    def unit(self) -> str:
        """The unit of the expression (pint form)."""
        ureg = registry()

        # units only: |x| has the unit of x, sign(x) none
        bare = self.expr.replace(sp.Abs, lambda x: x).replace(sp.sign, lambda x: sp.Integer(1))
        q = sp.lambdify(list(symbols(self.balance).values()), bare, modules=[{"sqrt": lambda x: x**0.5}, "math"])
        args = [ureg.Quantity(1.0, SYMBOLS[self.balance][n][0]) for n in symbols(self.balance)]
        try:
            return f"{ureg.Quantity(q(*args)).units:~C}"
        except Exception:  # noqa: BLE001 - exp/log of a dimensional value: no unit to give
            return "?"

    def coefficient_unit(self) -> str:
        """The unit of the coefficient that makes the term a force [N], heat flow [W] or mass flow [kg/s]."""
        ureg = registry()

        own = self.unit()
        if own == "?":
            return "?"
        u = ureg.Quantity(1.0, KIND_UNIT[self.kind]) / ureg.Quantity(1.0, own or "dimensionless")
        return f"{u.units:~C}" or "-"

    def function(self):
        """A numpy function of keyword arrays (the balance's symbols)."""
        syms = symbols(self.balance)
        f = sp.lambdify(list(syms.values()), self.expr, modules="numpy")
        names = list(syms)

        def evaluate(**values):
            return f(*(values[n] for n in names))

        return evaluate

    def code(self) -> str:
        """The expression as Python source for a numba hook (``math`` functions, symbols as locals)."""
        return sp.pycode(self.expr, fully_qualified_modules=True)


def _monomials(factors: Sequence[str], max_degree: int, max_power: dict[str, int]) -> list[tuple[str, ...]]:
    out = []
    for deg in range(1, max_degree + 1):
        for combo in itertools.combinations_with_replacement(factors, deg):
            if all(combo.count(f) <= max_power.get(f, deg) for f in set(combo)):
                out.append(combo)
    return out


def default_library(config=None, *, max_degree: int = 3) -> list[Term]:
    """The candidate terms for a configuration.

    Force: monomials of degree 1..``max_degree`` in ``dp, A, h, hdot`` with ``A`` and ``h`` at most to
    the first power (on a spherical cap ``A = pi (2 R h - h^2)``, so ``A^2``, ``A h`` and ``h^2`` are
    near copies of one another and a sparse fit cannot choose between them), plus ``dp A h / R``.
    Energy: heat flows ``A_wall dT`` times 1, ``dT``, ``dp``, ``u``; outflows ``A_wall dp``,
    ``A_wall rho dp``, ``A_wall sqrt(2 rho |dp|) sign(dp)`` (Bernoulli), ``A_wall dp |dp|`` and the
    Bernoulli leak times ``(|dp| / dp0)^n``, ``n = 1..max_degree`` (pores opening with pressure);
    every outflow has the sign of ``dp`` (into the chamber below ambient).

    Parameters
    ----------
    config : Config, optional
        The configuration (reserved: every configuration with contacts and chambers gets the same
        symbols; a configuration without contacts gets no force terms).
    """
    fs = symbols("force")
    terms = []
    with_contacts = config is None or bool(getattr(config, "surfaces", [True]))
    if with_contacts:
        for combo in _monomials(("dp", "A", "h", "hdot"), max_degree, {"A": 1, "h": 1}):
            terms.append(Term(sp.Mul(*(fs[f] for f in combo)), "force", "force"))
        # the patch growing with penetration relative to the lobe's size: one coefficient fits lobes of
        # every radius (dp A h alone needs one per radius)
        terms.append(Term(fs["dp"] * fs["A"] * fs["h"] / fs["R"], "force", "force"))
    es = symbols("energy")
    aw, dT, dp, rho, u = es["A_wall"], es["dT"], es["dp"], es["rho"], es["u"]
    for extra in (1, dT, dp, u):
        terms.append(Term(aw * dT * extra, "energy", "heat"))
    bernoulli = aw * sp.sqrt(2 * rho * sp.Abs(dp)) * sp.sign(dp)
    dp0 = es["dp0"]
    # pores opening with pressure: the Bernoulli leak times (|dp| / dp0)^n, dp0 the initial gauge
    # pressure; every outflow keeps the sign of dp (an odd power of dp, or dp^2, would drain a chamber
    # below ambient ever faster: a runaway the recalibration's simulations cannot integrate)
    opening = [bernoulli * (sp.Abs(dp) / dp0) ** n for n in range(1, max_degree + 1)]
    for expr in (aw * dp, aw * rho * dp, bernoulli, aw * dp * sp.Abs(dp), *opening):
        terms.append(Term(expr, "energy", "flow"))
    return terms


def _check_grammar(text: str, balance: str, source: str, field: str) -> None:
    allowed = set(SYMBOLS[balance]) | set(FUNCTIONS)
    expected = (
        f"an expression in {', '.join(SYMBOLS[balance])} with numbers, + - * / ** and "
        f"{', '.join(FUNCTIONS)} (e.g. 'dp*A*h/R')"
    )
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        raise SchemaError(f"term {text!r} does not parse", source=source, field=field, expected=expected) from None
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED_NODES):
            raise SchemaError(
                f"term {text!r} uses {type(node).__name__}", source=source, field=field, expected=expected
            )
        if isinstance(node, ast.Name) and node.id not in allowed:
            raise SchemaError(
                f"term {text!r} names {node.id!r}, not a symbol of the {balance} balance",
                source=source,
                field=field,
                expected=expected,
            )
        if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS):
            raise SchemaError(f"term {text!r} calls something else", source=source, field=field, expected=expected)
        if isinstance(node, ast.Constant) and not isinstance(node.value, int | float):
            raise SchemaError(f"term {text!r} has a non-number constant", source=source, field=field, expected=expected)


def parse_term(text: str, *, source: str = "terms", field: str | None = None) -> Term:
    """A user term from text: ``"<kind>: <expression>"``, kind ``force``, ``heat`` or ``flow``.

    Raises
    ------
    SchemaError
        The kind is unknown, the expression breaks the grammar, names a symbol the balance does not
        have, or is constant.
    """
    field = field or f"term {text!r}"
    kind, sep, body = str(text).partition(":")
    kind = kind.strip()
    balance = next((b for b, kinds in KINDS.items() if kind in kinds), None)
    if not sep or balance is None:
        raise SchemaError(
            f"term {text!r} has no kind",
            source=source,
            field=field,
            expected="'force: <expr>', 'heat: <expr>' or 'flow: <expr>'",
        )
    body = body.strip()
    _check_grammar(body, balance, source, field)
    local = {**symbols(balance), **FUNCTIONS}
    expr = sp.sympify(body, locals=local)
    if not expr.free_symbols:
        raise SchemaError(
            f"term {text!r} is a constant", source=source, field=field, expected="an expression of the state"
        )
    return Term(expr, balance, kind, source=source)


def library(config=None, user_terms: Sequence[str] = (), *, source: str = "terms") -> list[Term]:
    """The default library for ``config`` and the user's terms (duplicates dropped)."""
    terms = default_library(config)
    seen = {(t.kind, sp.srepr(t.expr)) for t in terms}
    for i, text in enumerate(user_terms):
        t = parse_term(text, source=source, field=f"term {i + 1} {str(text)!r}")
        key = (t.kind, sp.srepr(t.expr))
        if key not in seen:
            seen.add(key)
            terms.append(t)
    return terms
