"""Writes :mod:`auv_cosim.models.kernels.plant_forms`: the plant's RK4 step written out, one form per
structure of the shipped parameter sets.

A form is :meth:`auv_cosim.models.kernels.plant.PlantKernel.step`'s arithmetic as straight-line Python:
the same operations in the same order as :func:`auv_cosim.models.plant.step`, the loops over the
coefficients unrolled, the coefficients bound as locals, the four RK4 stages in one loop.
Where a matrix or surface coefficient of the parameter set is exactly +0.0 the form leaves
its product out of the sum. That changes at most the sign of a zero sum (a term ``0.0 * x``
is a signed zero, and adding a signed zero to a non-zero partial sum leaves it unchanged).
In round-to-nearest a sum of terms taken left to right is -0.0 only where every term is
-0.0 (an exact cancellation gives +0.0, and +0.0 stays +0.0 when a signed zero is added), so
a shortened sum that is +0.0 has a term that is not -0.0, and so has the full sum: both are
+0.0. Every sum with terms left out is therefore followed by a test: where it is -0.0, the
full sum is evaluated as the reference writes it. Every sum is the reference's to the bit.

A form fits a model whose damping terms have the form's structure (the same non-zero
linear, quadratic and product coefficients in the same order, the same control-surface rows)
and whose coefficients are +0.0 wherever the form leaves a product out; the values of all the
other coefficients are read from the model (:func:`auv_cosim.models.kernels.plant.coefficients`), so a
form serves any buoyancy, mass, actuator or coefficient value of that structure.

The generator also writes ``plant_forms.pxd`` (:func:`pxd_source`), read only by Cython when
an FMU build compiles the kernels: it declares each form's float locals and scalar arguments as
C doubles, so that the compiled form does its arithmetic on C doubles instead of Python float
objects. IEEE double operations in C compiled without contraction into fused multiply-adds and
without fast-math are CPython's float operations, so the compiled form stays bit-identical
(``math.cos``/``sin``/``sqrt`` stay the ``math`` module's, with its errors).

Run ``python -m auv_cosim.models.kernels.plant_codegen`` after a change to the plant's equations or to
the shipped parameter sets; a test checks that the checked-in module and declarations are this
output.
"""
from __future__ import annotations

import ast
import pprint
import sys
from pathlib import Path
from typing import Sequence

from ..dynamics import VehicleModel
from ..parameters import load_vehicle
from .plant import DROPPABLE, coefficients, is_positive_zero, structure

#: The forms written: (name, parameter set). Each is written with C_A(nu_r) included, so that it
#: serves the set with and without it (without, the added-mass products it keeps are products of
#: 0.0: the reference's operations).
FORMS = (("flatfish", "flatfish"), ("remus100", "remus100"))
OUTPUT = Path(__file__).with_name("plant_forms.py")
#: Cython's declarations for :data:`OUTPUT` (the C types of each form's locals).
DECLARATIONS = OUTPUT.with_suffix(".pxd")
#: A form's arguments (see :func:`form_source`) with their C types in the declarations: the
#: coefficients, the state, the saturated command, the step, the current and the disturbance.
_ARGUMENTS = (("coef", "tuple"), ("x", "object"), ("sat0", "double"), ("sat1", "double"), ("sat2", "double"),
              ("h", "double"), ("cur", "object"), ("td", "object"))
#: Locals of a form that are not floats (the RK4 stage counter).
_NOT_FLOAT = frozenset({"stage"})
_NU = ("u", "v", "w", "p", "q", "r")
_NU_R = ("ur", "vr", "wr", "p", "q", "r")
_PREFIX = {"M_inv": "mi", "M_C": "mc", "M_RB": "mr", "M_A_C": "ma", "M_A_lin": "ml", "surfaces": "sf",
           "linear": "dl", "quadratic": "dq", "products": "dp", "restoring": "g", "arm": "arm",
           "actuators": "act"}


class _Writer:
    """The lines of one form, the coefficients it reads and the products it leaves out."""

    def __init__(self, table: dict[str, tuple[float, ...]]) -> None:
        self.table = table
        self.lines: list[str] = []
        self.kept: list[tuple[str, int]] = []
        self.dropped: list[tuple[str, int]] = []

    def coef(self, key: str, index: int) -> str | None:
        """The local name of a coefficient, or None where the form leaves its products out."""
        if key in DROPPABLE and is_positive_zero(self.table[key][index]):
            if (key, index) not in self.dropped:
                self.dropped.append((key, index))
            return None
        if (key, index) not in self.kept:
            self.kept.append((key, index))
        return f"{_PREFIX[key]}{index}"

    def emit(self, indent: int, text: str) -> None:
        self.lines.append("    " * indent + text)

    def chain(self, indent: int, target: str, terms: Sequence[tuple[str, str | None, str]]) -> None:
        """``target = t0 op t1 op t2 ...`` (left to right) for terms (op, coefficient name or None for
        a product left out, the rest of the product: ``coefficient * rest``; a bare factor where
        the coefficient is "")."""
        def text(coef: str | None, rest: str) -> str:
            if coef == "":
                return rest
            return f"{'0.0' if coef is None else coef} * {rest}"

        full = "".join((f" {op} " if n else ("-" if op == "-" else "")) + text(c, rest)
                       for n, (op, c, rest) in enumerate(terms))
        kept = [(op, c, rest) for op, c, rest in terms if c is not None]
        if len(kept) == len(terms) or not kept:
            self.emit(indent, f"{target} = {full}")
            return
        short = "".join((f" {op} " if n else ("-" if op == "-" else "")) + text(c, rest)
                        for n, (op, c, rest) in enumerate(kept))
        self.emit(indent, f"{target} = {short}")
        self.emit(indent, f"if {target} == 0.0 and copysign(1.0, {target}) < 0.0:  # -0.0: the full sum's sign")
        self.emit(indent + 1, f"{target} = {full}")

    def mv6(self, indent: int, key: str, out: str, x: Sequence[str]) -> None:
        """out0..out5 = M x (``auv_cosim.models.dynamics._mv6``) for the 6x6 matrix ``key``."""
        for i in range(6):
            self.chain(indent, f"{out}{i}", [("+", self.coef(key, 6 * i + j), x[j]) for j in range(6)])

    def coriolis(self, indent: int, key: str, out: str, nu: Sequence[str]) -> None:
        """out0..out5 = C(nu) nu (``auv_cosim.models.dynamics._coriolis``) for the mass matrix ``key``."""
        P = f"P{out}"
        self.mv6(indent, key, P, nu)
        u, v, w, p, q, r = nu
        e = self.emit
        e(indent, f"{out}0 = {q} * {P}2 - {r} * {P}1")
        e(indent, f"{out}1 = {r} * {P}0 - {p} * {P}2")
        e(indent, f"{out}2 = {p} * {P}1 - {q} * {P}0")
        e(indent, f"{out}3 = {v} * {P}2 - {w} * {P}1 + {q} * {P}5 - {r} * {P}4")
        e(indent, f"{out}4 = {w} * {P}0 - {u} * {P}2 + {r} * {P}3 - {p} * {P}5")
        e(indent, f"{out}5 = {u} * {P}1 - {v} * {P}0 + {p} * {P}4 - {q} * {P}3")


def _derivative(wr: _Writer, struct) -> None:
    """The body of one stage: f0..f14 from (phi, theta, psi, u, ..., d_r) (PlantKernel.derivative)."""
    linear, quadratic, products, surface_rows = struct
    e = wr.emit
    n = 2
    e(n, "cth = cos(theta)")
    e(n, "if not (cth > COS_THETA_MIN or cth < -COS_THETA_MIN):")
    e(n + 1, "check_pitch(theta)  # raises, naming the pitch")
    e(n, "cphi = cos(phi)")
    e(n, "sphi = sin(phi)")
    e(n, "sth = sin(theta)")
    e(n, "cpsi = cos(psi)")
    e(n, "spsi = sin(psi)")
    e(n, "R0 = cpsi * cth")
    e(n, "R1 = -spsi * cphi + cpsi * sth * sphi")
    e(n, "R2 = spsi * sphi + cpsi * cphi * sth")
    e(n, "R3 = spsi * cth")
    e(n, "R4 = cpsi * cphi + sphi * sth * spsi")
    e(n, "R5 = -cpsi * sphi + sth * spsi * cphi")
    e(n, "R7 = cth * sphi")
    e(n, "R8 = cth * cphi")
    e(n, "if cur is None:")
    e(n + 1, "ur = u")
    e(n + 1, "vr = v")
    e(n + 1, "wr = w")
    e(n, "else:")
    e(n + 1, "bx = R0 * cx + R3 * cy + -sth * cz  # v_c^b = R^T v_c^e")
    e(n + 1, "by = R1 * cx + R4 * cy + R7 * cz")
    e(n + 1, "bz = R2 * cx + R5 * cy + R8 * cz")
    e(n + 1, "ur = u - bx")
    e(n + 1, "vr = v - by")
    e(n + 1, "wr = w - bz")
    # the control force (VehicleModel.control_force_floats)
    e(n, "qq = ur * abs(ur)")
    tau = {0: "thrust", 3: f"{wr.coef('arm', 0)} * thrust"}
    inner = []
    for row, i in enumerate(surface_rows):
        c = [wr.coef("surfaces", 6 * row + m) for m in range(6)]
        inner.append((i, [("+", c[0], "d_s"), ("+", c[1], "d_r"), ("+", c[2], "d_s * ads"), ("+", c[3], "d_r * adr"),
                          ("+", c[4], "d_s * d_s"), ("+", c[5], "d_r * d_r")]))
    if inner:
        e(n, "ads = abs(d_s)")
        e(n, "adr = abs(d_r)")
    for i, terms in inner:
        wr.chain(n, f"cs{i}", terms)
        base = tau.get(i, "0.0")
        tau[i] = f"{base} + qq * cs{i}"
    for i in range(6):
        e(n, f"tau{i} = {tau.get(i, '0.0')}")
    e(n, "if td is not None:")
    for i in range(6):
        e(n + 1, f"tau{i} = tau{i} + t{i}")
    e(n, "if cur is None:")
    wr.coriolis(n + 1, "M_C", "C", _NU)
    for i in range(6):
        e(n + 1, f"rhs{i} = tau{i} - C{i}")
    e(n, "else:")
    wr.coriolis(n + 1, "M_RB", "B", _NU)
    wr.coriolis(n + 1, "M_A_C", "A", _NU_R)
    e(n + 1, "nx = r * by - q * bz  # nu_c_dot = -omega x v_c^b")
    e(n + 1, "ny = p * bz - r * bx")
    e(n + 1, "nz = q * bx - p * by")
    for i in range(6):
        wr.chain(n + 1, f"rhs{i}", [("+", "", f"tau{i}"), ("-", "", f"B{i}"), ("-", "", f"A{i}"),
                                    ("+", wr.coef("M_A_lin", 3 * i), "nx"), ("+", wr.coef("M_A_lin", 3 * i + 1), "ny"),
                                    ("+", wr.coef("M_A_lin", 3 * i + 2), "nz")])
    e(n, "U = sqrt(ur * ur + vr * vr + wr * wr)")
    nr = _NU_R
    for j in sorted({j for _, j in quadratic}):
        e(n, f"aq{j} = abs({nr[j]})")
    for m, (i, j) in enumerate(linear):
        e(n, f"rhs{i} += {wr.coef('linear', m)} * U * {nr[j]}")
    for m, (i, j) in enumerate(quadratic):
        e(n, f"rhs{i} += {wr.coef('quadratic', m)} * aq{j} * {nr[j]}")
    for m, (i, a, b) in enumerate(products):
        e(n, f"rhs{i} += {wr.coef('products', m)} * {nr[a]} * {nr[b]}")
    g = [wr.coef("restoring", m) for m in range(7)]  # wb, n_wb, n_y, z_, x_, n_x, y_
    e(n, f"h0 = rhs0 - {g[0]} * sth")
    e(n, f"h1 = rhs1 - {g[1]} * cth * sphi")
    e(n, f"h2 = rhs2 - {g[1]} * cth * cphi")
    e(n, f"h3 = rhs3 - ({g[2]} * cth * cphi + {g[3]} * cth * sphi)")
    e(n, f"h4 = rhs4 - ({g[3]} * sth + {g[4]} * cth * cphi)")
    e(n, f"h5 = rhs5 - ({g[5]} * cth * sphi - {g[6]} * sth)")
    wr.mv6(n, "M_inv", "f", [f"h{i}" for i in range(6)])
    for i in range(6):  # nu_dot is f6..f11
        e(n, f"f{6 + i} = f{i}")
    tt, ts, rate = (wr.coef("actuators", m) for m in range(3))
    e(n, f"f12 = (sat0 - thrust) / {tt} if {tt} > 0.0 else 0.0")
    e(n, f"if {ts} > 0.0:")
    for i, (sat, a) in enumerate((("sat1", "d_s"), ("sat2", "d_r"))):
        e(n + 1, f"y = ({sat} - {a}) / {ts}")
        e(n + 1, f"y = -{rate} if -{rate} > y else y")
        e(n + 1, f"f{13 + i} = {rate} if {rate} < y else y")
    e(n, "else:")
    e(n + 1, "f13 = f14 = 0.0")
    e(n, "sq_cr = sphi * q + cphi * r")
    e(n, "f0 = R0 * u + R1 * v + R2 * w")
    e(n, "f1 = R3 * u + R4 * v + R5 * w")
    e(n, "f2 = -sth * u + R7 * v + R8 * w")
    e(n, "f3 = p + sq_cr * sth / cth")
    e(n, "f4 = cphi * q - sphi * r")
    e(n, "f5 = sq_cr / cth")


def _runs(items: Sequence[tuple[str, int]]) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """(group, index) pairs as runs: ((group, (index, ...)), ...) in the same order."""
    runs: list[tuple[str, list[int]]] = []
    for key, index in items:
        if not runs or runs[-1][0] != key:
            runs.append((key, []))
        runs[-1][1].append(index)
    return tuple((key, tuple(indices)) for key, indices in runs)


def _wrapped(wr: _Writer, indent: int, opening: str, items: Sequence[str], closing: str, width: int = 110) -> None:
    """``opening item, item, ... closing`` over lines of at most ``width`` characters."""
    pieces = [item + "," for item in items]
    pieces[-1] = pieces[-1][:-1]
    line = opening
    for piece in pieces:
        if len(line) + len(piece) + 1 > width - 4 * indent and line.strip() not in ("", opening.strip()):
            wr.emit(indent, line)
            line = "    "
        line += ("" if line.endswith(("(", "[", " ")) else " ") + piece
    wr.emit(indent, line + closing)


_STATE = ("", "", "", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "thrust", "d_s", "d_r")


def form_source(name: str, model: VehicleModel) -> str:
    """The source of one form's step function and its record."""
    table = coefficients(model)
    struct = structure(model)
    wr = _Writer(table)
    e = wr.emit
    _derivative(wr, struct)
    body, wr.lines = wr.lines, []
    e(0, f"def _step_{name}({', '.join(arg for arg, _ in _ARGUMENTS)}):")
    e(1, f'"""One RK4 step of the {name} form (see the module docstring)."""')
    names = [f"{_PREFIX[k]}{i}" for k, i in wr.kept]
    _wrapped(wr, 1, "(", names, ",) = coef")
    e(1, "x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14 = x")
    e(1, "phi, theta, psi, u, v, w, p, q, r, thrust, d_s, d_r = x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14")
    e(1, "if cur is not None:")
    e(2, "cx, cy, cz = cur")
    e(1, "if td is not None:")
    e(2, "t0, t1, t2, t3, t4, t5 = td")
    e(1, "half = 0.5 * h")
    e(1, "for stage in (0, 1, 2, 3):")
    wr.lines.extend(body)
    for stage, (acc, step) in enumerate((("f{i}", "half"), ("k{i} + 2.0 * f{i}", "half"),
                                         ("k{i} + 2.0 * f{i}", "h"), ("k{i} + f{i}", None))):
        e(2, ("if" if stage == 0 else "elif") + f" stage == {stage}:" if stage < 3 else "else:")
        for i in range(15):
            e(3, f"k{i} = {acc.format(i=i)}")
        if step is not None:
            for i in range(3, 15):
                e(3, f"{_STATE[i]} = x{i} + {step} * f{i}")
    e(1, "sixth = h / 6.0")
    _wrapped(wr, 1, "return [", [f"x{i} + sixth * k{i}" for i in range(15)], "]")
    e(0, "")
    e(0, "")
    e(0, f"_{name.upper()} = (")
    e(1, f"{name!r},")
    for part in (struct, _runs(wr.dropped), _runs(wr.kept)):
        for line in (pprint.pformat(part, width=110, compact=True) + ",").splitlines():
            e(1, line)
    e(1, f"_step_{name})")
    return "\n".join(wr.lines) + "\n"


_HEADER = '''"""The plant's RK4 step written out per structure of the shipped parameter sets (generated by
:mod:`auv_cosim.models.kernels.plant_codegen`; do not edit: run ``python -m auv_cosim.models.kernels.plant_codegen``).

Each form is ``(name, structure, products left out, coefficients read, step)``, the middle two as
runs ``((group, (index, ...)), ...)`` of :func:`auv_cosim.models.kernels.plant.coefficients`; see
:mod:`auv_cosim.models.kernels.plant_codegen` for what a form does and when it fits a model.
"""
from math import copysign, cos, sin, sqrt

from ..kinematics import COS_THETA_MIN, check_pitch
'''


def source() -> str:
    """The text of :mod:`auv_cosim.models.kernels.plant_forms`."""
    parts = [_HEADER]
    for name, vehicle in FORMS:
        params = load_vehicle(vehicle).replace(added_mass_coriolis=True)
        parts.append("\n\n" + form_source(name, VehicleModel.from_parameters(params)))
    parts.append("\n\nFORMS = (" + ", ".join(f"_{name.upper()}" for name, _ in FORMS) + ")\n")
    return "".join(parts)


def pxd_source(module_text: str) -> str:
    """The text of ``plant_forms.pxd`` for the module ``module_text``: per form, every local
    that is assigned a float (all but the stage counter and the arguments) as a C double."""
    lines = ["# Cython's declarations for plant_forms.py (generated by auv_cosim.models.kernels.plant_codegen; do not edit).",
             "# Read only when an FMU build compiles the kernels: the forms' floats are C doubles there.",
             "cimport cython", ""]
    arguments = {arg for arg, _ in _ARGUMENTS}
    for node in ast.parse(module_text).body:
        if not (isinstance(node, ast.FunctionDef) and node.name.startswith("_step_")):
            continue
        stored = {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        floats = sorted(stored - arguments - _NOT_FLOAT)
        lines.append("@cython.locals(")
        lines.extend(f"    {name}=cython.double," for name in floats)
        lines.append(")")
        signature = ", ".join(f"{kind} {arg}" for arg, kind in _ARGUMENTS)
        lines.extend([f"cpdef list {node.name}({signature})", ""])
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Write the module and its declarations; with ``--check``, exit 1 where a checked-in file differs."""
    args = sys.argv[1:] if argv is None else list(argv)
    text = source()
    files = ((OUTPUT, text), (DECLARATIONS, pxd_source(text)))
    if args == ["--check"]:
        stale = [path for path, wanted in files
                 if (path.read_text(encoding="utf-8") if path.exists() else "") != wanted]
        for path in stale:
            print(f"{path} is out of date: run python -m auv_cosim.models.kernels.plant_codegen", file=sys.stderr)
        return 1 if stale else 0
    for path, wanted in files:
        path.write_text(wanted, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
