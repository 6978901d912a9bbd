"""Lowering a read DAVE-ML model to the flat program :mod:`flightdyn.daveml.kernel` runs,
and the model's own check data run through that same compiled kernel.

The lowering sorts the variables a requested set of outputs needs into dependency order
(a cycle is an error naming its variables), gives every variable, constant and
intermediate value a register, turns each calculation into instructions and each function
into shared breakpoint lookups plus one table interpolation, fuses each table
interpolation, multiply-add or division with a multiply-add that reads its value, and packs
instructions, table data and initial register values into one float64 array.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from . import kernel as kr
from .model import DaveModel, Function, Table
from .units import si_factor

_BINARY = {"divide": kr.OP_DIV, "power": kr.OP_POW, "atan2": kr.OP_ATAN2,
           "quotient": kr.OP_QUOTIENT, "rem": kr.OP_REM, "lt": kr.OP_LT, "leq": kr.OP_LE,
           "gt": kr.OP_GT, "geq": kr.OP_GE, "eq": kr.OP_EQ, "neq": kr.OP_NE,
           "xor": kr.OP_XOR}
_CHAIN = {"plus": kr.OP_ADD, "times": kr.OP_MUL, "min": kr.OP_MIN, "max": kr.OP_MAX,
          "and": kr.OP_AND, "or": kr.OP_OR}
_UNARY = {"abs": kr.OP_ABS, "sin": kr.OP_SIN, "cos": kr.OP_COS, "tan": kr.OP_TAN,
          "arcsin": kr.OP_ASIN, "arccos": kr.OP_ACOS, "arctan": kr.OP_ATAN,
          "exp": kr.OP_EXP, "ln": kr.OP_LN, "sinh": kr.OP_SINH, "cosh": kr.OP_COSH,
          "tanh": kr.OP_TANH, "floor": kr.OP_FLOOR, "ceiling": kr.OP_CEIL, "not": kr.OP_NOT}
_RECIPROCAL = {"sec": kr.OP_COS, "csc": kr.OP_SIN, "cot": kr.OP_TAN}
# constant folding: operators on constants evaluated once, here (IEEE doubles, as the kernel)
_FOLD = {"plus": lambda *a: _chain(lambda x, y: x + y, a),
         "times": lambda *a: _chain(lambda x, y: x * y, a),
         "minus": lambda x, y=None: -x if y is None else x - y,
         "divide": lambda x, y: x / y,
         "power": lambda x, y: x * x if y == 2.0 else x ** y,
         "sin": math.sin, "cos": math.cos, "tan": math.tan, "exp": math.exp, "abs": abs}


def _chain(f, args):
    acc = args[0]
    for a in args[1:]:
        acc = f(acc, a)
    return acc


# Written as a * b + c, exactly (x * 1 and x * -1 are exact, x + 0 is x up to the sign of
# a zero): every such instruction takes the same branch of the interpreter's dispatch, which
# the processor then predicts; mixed opcodes cost a misprediction each.
_AS_MULADD = (kr.OP_ADD, kr.OP_SUB, kr.OP_MUL, kr.OP_COPY, kr.OP_NEG)

_MODES = {"linear": 0, "floor": kr.LOOK_FLOOR, "ceiling": kr.LOOK_CEIL,
          "discrete": kr.LOOK_NEAREST}
_EXTRAP = {"neither": 0, "min": kr.LOOK_EXTRAP_LO, "max": kr.LOOK_EXTRAP_HI,
           "both": kr.LOOK_EXTRAP_LO | kr.LOOK_EXTRAP_HI}


class Program:
    """A DAVE-ML model lowered to a flat program.

    ``outputs`` (varIDs or names) selects what to compute; by default every output
    variable.  ``reg`` maps each computed variable's varID to its register; ``packed`` is
    the array the kernel reads (the program block starts at index 0).
    """

    def __init__(self, model: DaveModel, outputs: Iterable[str] | None = None):
        self.model = model
        if outputs is None:
            wanted = [v.varid for v in model.outputs] or list(model.variables)
        else:
            wanted = []
            for name in outputs:
                v = model.variable(name)
                if v is None:
                    raise model.error(None, f"no variable {name!r} in this model")
                wanted.append(v.varid)
        self.sources = {f.output: f for f in model.functions}
        self.order = self._sort(wanted)
        self.reg: dict[str, int] = {v: i for i, v in enumerate(self.order)}
        self.init: list[float] = [math.nan] * len(self.order)
        self.ops: list[list[float]] = []
        self.data: list[float] = []
        self._consts: dict[float, int] = {}
        self._lookups: dict[tuple, int] = {}
        self._tables: dict[str, int] = {}
        for varid in self.order:
            self._emit(varid)
        self.ops = _schedule(_fuse(_schedule(self.ops, self.data), self.data), self.data)
        self.packed = self._pack()
        self.packed.setflags(write=False)

    # -- ordering ---------------------------------------------------------------------------
    def _deps(self, varid: str) -> list[str]:
        v = self.model.variables[varid]
        if v.is_input:
            return []
        if v.calculation is not None:
            from .mathml import references
            return [r for r, _ in references(v.calculation)]
        if varid in self.sources:
            return [i.varid for i in self.sources[varid].inputs]
        return []

    def _sort(self, wanted: list[str]) -> list[str]:
        order, state = [], {}
        for root in wanted:
            stack = [(root, iter(self._deps(root)))]
            state[root] = state.get(root, 0) or 1
            if state[root] == 2:
                continue
            path = [root]
            while stack:
                node, deps = stack[-1]
                nxt = next(deps, None)
                if nxt is None:
                    stack.pop()
                    path.pop()
                    state[node] = 2
                    order.append(node)
                    continue
                s = state.get(nxt, 0)
                if s == 1:
                    cycle = path[path.index(nxt):] + [nxt]
                    v = self.model.variables[nxt]
                    raise self.model.error(v.line, "the variables depend on each other in a "
                                                   f"cycle: {' -> '.join(cycle)}")
                if s == 0:
                    state[nxt] = 1
                    stack.append((nxt, iter(self._deps(nxt))))
                    path.append(nxt)
        return order

    # -- registers and instructions ----------------------------------------------------------
    def _new(self, n: int = 1, value: float = math.nan) -> int:
        r = len(self.init)
        self.init.extend([value] * n)
        return r

    def _const(self, value: float) -> int:
        key = float(value)
        if key not in self._consts or math.isnan(key):
            self._consts[key] = self._new(1, key)
        return self._consts[key]

    def _op(self, code: int, out: int, *args: float) -> int:
        if code in _AS_MULADD:       # one instruction for all the affine ones: see _AS_MULADD
            a = args[0]
            b = args[1] if len(args) > 1 else a
            one, zero, minus = (self._const(1.0), self._const(0.0), self._const(-1.0))
            code, args = kr.OP_MULADD, {kr.OP_ADD: (a, one, b), kr.OP_SUB: (b, minus, a),
                                        kr.OP_MUL: (a, b, zero), kr.OP_COPY: (a, one, zero),
                                        kr.OP_NEG: (a, minus, zero)}[code]
        ins = [float(code), float(out)] + [float(a) for a in args]
        self.ops.append(ins + [0.0] * (kr.OP_WIDTH - len(ins)))
        return out

    def _emit(self, varid: str) -> None:
        v = self.model.variables[varid]
        r = self.reg[varid]
        if v.is_input:
            self.init[r] = math.nan if v.initial is None else v.initial
        elif v.calculation is not None:
            self._expr(v.calculation, r)
        elif varid in self.sources:
            self._function(self.sources[varid], r)
        elif v.initial is not None:
            self.init[r] = v.initial
        else:
            raise self.model.error(v.line, f"variable {varid!r} has no calculation, no "
                                           "function, no initialValue and is not an input")
        if v.min_value is not None:
            self._op(kr.OP_MAX, r, r, self._const(v.min_value))
        if v.max_value is not None:
            self._op(kr.OP_MIN, r, r, self._const(v.max_value))

    def _expr(self, e, out: int | None = None) -> int:
        kind = e[0]
        if kind == "cn":
            if out is None:
                return self._const(e[1])
            return self._op(kr.OP_COPY, out, self._const(e[1]))
        if kind == "ci":
            src = self.reg[e[1]]
            return src if out is None else self._op(kr.OP_COPY, out, src)
        target = self._new() if out is None else out
        if kind == "piecewise":
            _, _, pieces, otherwise = e
            rest = self._expr(otherwise) if otherwise is not None else self._const(math.nan)
            for i in reversed(range(len(pieces))):
                value, cond = pieces[i]
                c, v = self._expr(cond), self._expr(value)
                rest = self._op(kr.OP_SELECT, target if i == 0 else self._new(), c, v, rest)
            if rest != target:
                self._op(kr.OP_COPY, target, rest)
            return target
        if kind == "plus":
            return self._sum(e[2:], target)
        args = [self._expr(a) for a in e[2:]]
        consts = {r: v for v, r in self._consts.items()}
        if kind in _FOLD and all(a in consts for a in args):
            try:
                value = _FOLD[kind](*(consts[a] for a in args))
            except (OverflowError, ValueError, ZeroDivisionError):
                value = None
            if isinstance(value, float) and math.isfinite(value):
                if out is None:
                    return self._const(value)
                return self._op(kr.OP_COPY, out, self._const(value))
        if kind == "minus":
            if len(args) == 1:
                return self._op(kr.OP_NEG, target, args[0], args[0])
            return self._op(kr.OP_SUB, target, args[0], args[1])
        if kind in _CHAIN:
            if len(args) == 1:
                return self._op(kr.OP_COPY, target, args[0])
            acc = args[0]
            for i, a in enumerate(args[1:]):
                last = i == len(args) - 2
                acc = self._op(_CHAIN[kind], target if last else self._new(), acc, a)
            return acc
        if kind in _BINARY:
            return self._op(_BINARY[kind], target, args[0], args[1])
        if kind in _UNARY:
            return self._op(_UNARY[kind], target, args[0], args[0])
        if kind in _RECIPROCAL:
            t = self._op(_RECIPROCAL[kind], self._new(), args[0], args[0])
            return self._op(kr.OP_DIV, target, self._const(1.0), t)
        raise AssertionError(f"operator {kind!r} passed the reader but has no instruction")

    def _sum(self, terms, target: int) -> int:
        """plus(...): left to right, each product of two or more factors fused with the sum
        so far into one multiply-add (the same two roundings as separate instructions)."""
        acc = None
        for i, t in enumerate(terms):
            last = i == len(terms) - 1
            dest = target if last else None
            if acc is not None and t[0] == "times" and len(t) >= 4:
                factors = [self._expr(x) for x in t[2:]]
                prod = factors[0]
                for f in factors[1:-1]:
                    prod = self._op(kr.OP_MUL, self._new(), prod, f)
                acc = self._op(kr.OP_MULADD, self._new() if dest is None else dest, prod,
                               factors[-1], acc)
                continue
            r = self._expr(t)
            if acc is None:
                acc = r if not last else self._op(kr.OP_COPY, target, r)
            else:
                acc = self._op(kr.OP_ADD, self._new() if dest is None else dest, acc, r)
        return acc

    def _function(self, f: Function, out: int) -> None:
        table = f.table
        if table.points is not None:
            table = _gridded(self.model, f)
        bps = [self.model.breakpoints[b] for b in table.bpids]
        looks = []
        for inp, bp in zip(f.inputs, bps):
            key = (inp.varid, bp.bpid, inp.lo, inp.hi, inp.extrapolate, inp.interpolate)
            if key not in self._lookups:
                off = self._store(bp.values)
                lim = self._store([inp.lo, inp.hi])
                r = self._new(2)
                self._op(kr.OP_LOOKUP, r, self.reg[inp.varid], off, len(bp.values), lim,
                         _EXTRAP[inp.extrapolate] | _MODES[inp.interpolate])
                self._lookups[key] = r
            looks.append(self._lookups[key])
        tkey = f"{table.tid}@{id(table)}"
        shape = table.data.shape
        if tkey not in self._tables:       # a 2-D table's row length just before its data
            head = [shape[1]] if len(shape) == 2 else []
            self._tables[tkey] = self._store(head + list(table.data.ravel())) + len(head)
        data = self._tables[tkey]
        if len(looks) == 1:
            self._op(kr.OP_TABLE1, out, looks[0], data)
        elif len(looks) == 2:
            self._op(kr.OP_TABLE2, out, looks[0], looks[1], data)
        else:
            strides = np.cumprod((shape + (1,))[::-1])[::-1][1:]
            desc = [len(looks), data]
            for r, s in zip(looks, strides):
                desc += [r, int(s)]
            self._op(kr.OP_TABLEN, out, self._store(desc))

    def _store(self, values) -> int:
        """Append to the data area; the offset is relative to the block start."""
        off = kr.PR_HEADER + len(self.data)
        self.data.extend(float(x) for x in values)
        return off

    def _pack(self) -> np.ndarray:
        ops_off = kr.PR_HEADER + len(self.data)
        init_off = ops_off + kr.OP_WIDTH * len(self.ops)
        k = np.zeros(init_off + len(self.init))
        k[kr.PR_NREGS], k[kr.PR_NOPS] = len(self.init), len(self.ops)
        k[kr.PR_INIT], k[kr.PR_OPS] = init_off, ops_off
        k[kr.PR_HEADER:ops_off] = self.data
        if self.ops:
            k[ops_off:init_off] = np.array(self.ops).ravel()
        k[init_off:] = self.init
        return k

    # -- evaluation in Python (through the compiled kernel) --------------------------------
    def evaluate(self, inputs: Mapping[str, complex | float] | None = None) -> dict:
        """Every computed variable (varID -> value) for inputs given by varID or name, in
        the model's own units; inputs not given take their initialValue."""
        regs = np.array(self.init, dtype=float)
        values = dict(inputs or {})
        if any(isinstance(x, complex) or np.iscomplexobj(x) for x in values.values()):
            regs = regs.astype(complex)
        for name, x in values.items():
            v = self.model.variable(name)
            if v is None:
                raise self.model.error(None, f"{name!r} is not a variable of this model")
            if not v.is_input:
                raise self.model.error(v.line, f"{name!r} is not an input (no <isInput/>)")
            if v.varid in self.reg:          # else the requested outputs do not need it
                regs[self.reg[v.varid]] = x
        kr.run_program(self.packed, 0, regs)
        return {v: regs[r] for v, r in self.reg.items()}


_PRODUCERS = {kr.OP_TABLE1: kr.OP_TABLE1_FACTOR, kr.OP_TABLE2: kr.OP_TABLE2_FACTOR,
              kr.OP_MULADD: kr.OP_MULADD_FACTOR, kr.OP_DIV: kr.OP_DIV_FACTOR}
_PRODUCER_OF = {fused: op for op, fused in _PRODUCERS.items()}


def _operands(ins, data):
    """(registers read, registers written) by one instruction."""
    op, out, a, b, c = int(ins[0]), int(ins[1]), int(ins[2]), int(ins[3]), int(ins[4])
    if op >= kr.OP_FUSED:
        producer = _PRODUCER_OF[op - (op - kr.OP_FUSED) % 2]     # its FACTOR form
        reads, writes = _operands([producer] + list(ins[1:5]) + [0.0] * 3, data)
        return reads + (int(ins[5]), int(ins[6])), writes + (int(ins[7]),)
    if op == kr.OP_LOOKUP:
        return (a,), (out, out + 1)
    if op == kr.OP_TABLE1:
        return (a, a + 1), (out,)
    if op == kr.OP_TABLE2:
        return (a, a + 1, b, b + 1), (out,)
    if op == kr.OP_TABLEN:
        off = a - kr.PR_HEADER
        regs = [int(r) for r in data[off + 2:off + 2 + 2 * int(data[off]):2]]
        return tuple(regs) + tuple(r + 1 for r in regs), (out,)
    if op in (kr.OP_SELECT, kr.OP_MULADD):
        return (a, b, c), (out,)
    return (a, b), (out,)


def _fuse(ops, data):
    """Fuse each producer (a table interpolation, multiply-add or division) with a later
    multiply-add that reads its value exactly once, into one instruction at the
    multiply-add's place: the producer moves down, so nothing in between may read or write
    its register or write what it reads.  The same operations in the same order (products
    are commutative), so the same values; one dispatch fewer per pair."""
    ops = [list(ins) for ins in ops]
    rw = [_operands(ins, data) for ins in ops]
    gone = [False] * len(ops)
    for k, y in enumerate(ops):
        if int(y[0]) != kr.OP_MULADD:
            continue
        operands = [int(y[2]), int(y[3]), int(y[4])]
        for pos, v in enumerate(operands):
            if operands.count(v) != 1 or v == int(y[1]):
                continue
            i = next((m for m in range(k - 1, -1, -1) if not gone[m] and v in rw[m][1]), None)
            if i is None or int(ops[i][0]) not in _PRODUCERS or len(rw[i][1]) != 1:
                continue
            if any(not gone[m] and (v in rw[m][0] or v in rw[m][1]
                                    or any(w in rw[i][0] for w in rw[m][1]))
                   for m in range(i + 1, k)):
                continue
            rest = [r for j, r in enumerate(operands) if j != pos]
            code = _PRODUCERS[int(ops[i][0])] + (1 if pos == 2 else 0)
            # as a factor: v * rest[0] + rest[1]; as the addend: rest[0] * rest[1] + v
            ops[k] = [float(code)] + ops[i][1:5] + [float(rest[0]), float(rest[1]), y[1]]
            rw[k] = _operands(ops[k], data)
            gone[i] = True
            break
    return [ins for ins, g in zip(ops, gone) if not g]


def _schedule(ops, data):
    """Reorder instructions by dependency level, and within a level by opcode: runs of
    the same instruction are what keeps the interpreter's dispatch branch predictable.
    An instruction's level exceeds that of every earlier one it must follow (the last
    writer of what it reads, and the readers and writer of what it overwrites)."""
    writer, readers = {}, {}
    levels = []
    for ins in ops:
        reads, writes = _operands(ins, data)
        level = 0
        for r in reads:
            level = max(level, writer.get(r, -1) + 1)
        for w in writes:
            level = max(level, writer.get(w, -1) + 1, readers.get(w, -1) + 1)
        levels.append(level)
        for r in reads:
            readers[r] = max(readers.get(r, -1), level)
        for w in writes:
            writer[w] = level
            readers.pop(w, None)
    order = sorted(range(len(ops)), key=lambda i: (levels[i], ops[i][0], i))
    return [ops[i] for i in order]


def _gridded(model: DaveModel, f: Function) -> Table:
    """An ungridded table whose points fill a full rectilinear grid, as a gridded table
    (scattered points are refused: S-119 leaves their interpolation to the tool)."""
    pts = f.table.points
    axes = [np.unique(pts[:, d]) for d in range(pts.shape[1] - 1)]
    shape = tuple(len(a) for a in axes)
    if any(n < 2 for n in shape) or int(np.prod(shape)) != len(pts):
        raise model.error(f.table.line, f"ungridded table {f.table.tid!r}: its "
                                        f"{len(pts)} points do not fill a rectilinear grid "
                                        "(scattered-point interpolation is not supported)")
    data = np.full(shape, np.nan)
    idx = tuple(np.searchsorted(a, pts[:, d]) for d, a in enumerate(axes))
    data[idx] = pts[:, -1]
    if np.isnan(data).any():
        raise model.error(f.table.line, f"ungridded table {f.table.tid!r}: a grid point "
                                        "is given twice")
    bpids = []
    for d, a in enumerate(axes):
        bpid = f"{f.table.tid}:{d}"
        from .model import Breakpoints
        model.breakpoints[bpid] = Breakpoints(bpid, bpid, "", a, f.table.line)
        bpids.append(bpid)
    return Table(f.table.tid, f.table.line, tuple(bpids), data)


# ---------------------------------------------------------------------------------------
# Check data

DEFAULT_TOL = 1e-6      # relative, for check outputs that state no tolerance


@dataclass(frozen=True)
class CheckValue:
    name: str
    units: str
    expected: float
    got: float
    tol: float

    @property
    def ok(self) -> bool:
        return abs(self.got - self.expected) <= self.tol

    @property
    def error(self) -> float:
        return abs(self.got - self.expected)


@dataclass(frozen=True)
class ShotResult:
    name: str
    line: int
    values: tuple              # CheckValue

    @property
    def ok(self) -> bool:
        return all(v.ok for v in self.values)

    @property
    def worst(self) -> float:
        """Largest |error| / tolerance (<= 1 passes)."""
        return max((v.error / v.tol if v.tol > 0 else (0.0 if v.ok else math.inf)
                    for v in self.values), default=0.0)


@dataclass(frozen=True)
class CheckReport:
    path: str
    shots: tuple               # ShotResult

    @property
    def ok(self) -> bool:
        return all(s.ok for s in self.shots)

    def lines(self) -> list[str]:
        out = []
        for s in self.shots:
            bad = [v for v in s.values if not v.ok]
            status = "ok" if not bad else "FAILED"
            out.append(f"check case '{s.name}': {status} ({len(s.values)} outputs, largest "
                       f"error {s.worst:.3g} of the tolerance)")
            for v in bad:
                out.append(f"  {v.name} = {v.got:.12g} {v.units}, expected {v.expected:.12g}"
                           f" +- {v.tol:g}")
        return out


def _in_units(model, v, value, units, line):
    if not units or units == v.units:
        return value
    a, b = si_factor(units), si_factor(v.units)
    if a is None or b is None:
        raise model.error(line, f"check signal {v.name!r} is in {units!r}, the variable in "
                                f"{v.units!r}: flightdyn cannot convert between them")
    return value * a / b


def run_checks(model: DaveModel) -> CheckReport:
    """Evaluate every static shot of the file's checkData through the compiled kernel and
    compare each check output with the file's tolerance (absolute, in the signal's units;
    ``DEFAULT_TOL`` relative where the file gives none)."""
    if not model.checks:
        return CheckReport(model.path, ())
    wanted = set()
    for shot in model.checks:
        for s in shot.outputs:
            v = model.variable(s.name)
            if v is None:
                raise model.error(s.line, f"check case {shot.name!r}: output {s.name!r} "
                                          "names no variable of this model")
            wanted.add(v.varid)
    program = Program(model, sorted(wanted, key=list(model.variables).index))
    shots = []
    for shot in model.checks:
        inputs = {}
        for s in shot.inputs:
            v = model.variable(s.name)
            if v is None:
                raise model.error(s.line, f"check case {shot.name!r}: input {s.name!r} names "
                                          "no variable of this model")
            if v.varid in program.reg:
                inputs[v.varid] = _in_units(model, v, s.value, s.units, s.line)
        got = program.evaluate(inputs)
        values = []
        for s in shot.outputs:
            v = model.variable(s.name)
            value = float(np.real(got[v.varid]))
            expected = _in_units(model, v, s.value, s.units, s.line)
            scale = 1.0 if not s.units or s.units == v.units else \
                si_factor(s.units) / si_factor(v.units)
            tol = (s.tol * scale if s.tol is not None
                   else DEFAULT_TOL * max(1.0, abs(expected)))
            values.append(CheckValue(s.name, v.units, expected, value, tol))
        shots.append(ShotResult(shot.name, shot.line, tuple(values)))
    return CheckReport(model.path, tuple(shots))
