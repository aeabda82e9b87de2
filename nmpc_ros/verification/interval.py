"""Interval arithmetic over a CasADi SX function: sound bounds on its outputs over boxes of inputs.

The function's own algorithm (``Function.instruction_*``) is replayed with every value an interval
[lo, hi], vectorized over a batch of boxes. Every result is widened outwards by a relative 2⁻⁴⁸ (plus
the smallest normal number) so that rounding in numpy's arithmetic and its sin/cos (within a few ulp)
cannot make a bound too tight: the enclosure contains the exact real value of the function on the box.
"""
import casadi as ca
import numpy as np

PAD = 2.0 ** -48
TINY = np.finfo(float).tiny


def _out(lo, hi):
    """Widen [lo, hi] outwards to cover floating-point rounding."""
    return lo - (np.abs(lo) * PAD + TINY), hi + (np.abs(hi) * PAD + TINY)


def _mul(a, b):
    p = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
    return np.min(p, axis=0), np.max(p, axis=0)


def _inv(a):
    if np.any((a[0] <= 0) & (a[1] >= 0)):
        raise ArithmeticError('interval division by an interval that contains 0')
    return 1 / a[1], 1 / a[0]


def _sq(a):
    lo = np.where((a[0] <= 0) & (a[1] >= 0), 0.0, np.minimum(a[0] ** 2, a[1] ** 2))
    return lo, np.maximum(a[0] ** 2, a[1] ** 2)


def _sin(a, shift=0.0):
    """sin over [lo + shift, hi + shift]: the end values, and ±1 where a crest or trough lies inside."""
    lo, hi = a[0] + shift, a[1] + shift
    s_lo, s_hi = np.sin(lo), np.sin(hi)
    crest = np.floor((hi - np.pi / 2) / (2 * np.pi)) * 2 * np.pi + np.pi / 2 >= lo  # π/2 + 2kπ in range
    trough = np.floor((hi + np.pi / 2) / (2 * np.pi)) * 2 * np.pi - np.pi / 2 >= lo
    wide = hi - lo >= 2 * np.pi
    return (np.where(trough | wide, -1.0, np.minimum(s_lo, s_hi)),
            np.where(crest | wide, 1.0, np.maximum(s_lo, s_hi)))


def _pow(a, n):
    if n != int(n) or n < 0:
        raise ArithmeticError(f'interval power needs a non-negative integer exponent, got {n}')
    n = int(n)
    if n % 2 == 0:
        lo, hi = _sq(a)
        return (lo ** (n // 2), hi ** (n // 2)) if n else (np.ones_like(lo), np.ones_like(hi))
    return a[0] ** n, a[1] ** n


def _cmp(a, b, strict):
    """A comparison as an interval in {0, 1}: [1, 1] surely true, [0, 0] surely false, else [0, 1]."""
    true = a[1] < b[0] if strict else a[1] <= b[0]
    false = a[0] >= b[1] if strict else a[0] > b[1]
    return np.where(true, 1.0, 0.0), np.where(false, 0.0, 1.0)


def _if_else_zero(c, x):
    """c ? x : 0 with c an interval in {0, 1} (widened by rounding padding, hence the 0.5 thresholds)."""
    maybe = c[1] > 0.5
    surely = c[0] > 0.5
    lo = np.where(surely, x[0], np.where(maybe, np.minimum(x[0], 0.0), 0.0))
    hi = np.where(surely, x[1], np.where(maybe, np.maximum(x[1], 0.0), 0.0))
    return lo, hi


UNARY = {
    ca.OP_ASSIGN: lambda a: a,
    ca.OP_NEG: lambda a: (-a[1], -a[0]),
    ca.OP_SQ: _sq,
    ca.OP_TWICE: lambda a: (2 * a[0], 2 * a[1]),
    ca.OP_SIN: _sin,
    ca.OP_COS: lambda a: _sin(a, np.pi / 2),
    ca.OP_INV: _inv,
    ca.OP_FABS: lambda a: (np.where((a[0] <= 0) & (a[1] >= 0), 0.0, np.minimum(abs(a[0]), abs(a[1]))),
                           np.maximum(abs(a[0]), abs(a[1]))),
    ca.OP_NOT: lambda a: (1.0 - a[1], 1.0 - a[0]),  # on comparison results in {0, 1}
    ca.OP_SQRT: lambda a: (np.sqrt(np.maximum(a[0], 0.0)), np.sqrt(np.maximum(a[1], 0.0))),
}
BINARY = {
    ca.OP_ADD: lambda a, b: (a[0] + b[0], a[1] + b[1]),
    ca.OP_SUB: lambda a, b: (a[0] - b[1], a[1] - b[0]),
    ca.OP_MUL: _mul,
    ca.OP_DIV: lambda a, b: _mul(a, _inv(b)),
    ca.OP_FMIN: lambda a, b: (np.minimum(a[0], b[0]), np.minimum(a[1], b[1])),
    ca.OP_FMAX: lambda a, b: (np.maximum(a[0], b[0]), np.maximum(a[1], b[1])),
    ca.OP_LT: lambda a, b: _cmp(a, b, True),
    ca.OP_LE: lambda a, b: _cmp(a, b, False),
    ca.OP_IF_ELSE_ZERO: _if_else_zero,
}


class IntervalFunction:
    """Sound interval enclosure of a CasADi SX Function with one dense vector input and output.

    ``f(lo, hi)`` with lo, hi (B, n_in) the corners of B boxes returns (lo, hi) (B, n_out) bounding the
    function over each box. Raises ArithmeticError where an enclosure is undefined (e.g. a divisor
    interval containing 0), NotImplementedError for an operation it does not know.
    """

    def __init__(self, f: ca.Function):
        if f.n_in() != 1 or f.n_out() != 1:
            raise ValueError('IntervalFunction needs a function with one input and one output')
        self.f = f if f.is_a('SXFunction') else f.expand()
        self.n_in, self.n_out = self.f.nnz_in(0), self.f.nnz_out(0)
        self.program = []
        for k in range(self.f.n_instructions()):
            op = self.f.instruction_id(k)
            if op not in UNARY and op not in BINARY and op not in (ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT,
                                                                      ca.OP_CONSTPOW, ca.OP_POW):
                raise NotImplementedError(f'interval arithmetic for CasADi operation {op} is not implemented')
            self.program.append((op, self.f.instruction_input(k), self.f.instruction_output(k),
                                 self.f.instruction_constant(k)))

    def __call__(self, lo, hi):
        lo, hi = np.atleast_2d(lo).astype(float), np.atleast_2d(hi).astype(float)
        B = lo.shape[0]
        work, constants = {}, {}
        out_lo, out_hi = np.zeros((B, self.n_out)), np.zeros((B, self.n_out))
        for k, (op, i, o, c) in enumerate(self.program):
            if op == ca.OP_INPUT:
                work[o[0]] = (lo[:, i[1]], hi[:, i[1]])
            elif op == ca.OP_OUTPUT:
                out_lo[:, o[1]], out_hi[:, o[1]] = work[i[0]]
            elif op == ca.OP_CONST:
                work[o[0]] = (np.full(B, c), np.full(B, c))
                constants[o[0]] = c
            elif op in (ca.OP_CONSTPOW, ca.OP_POW):
                if i[1] not in constants:
                    raise NotImplementedError('interval power with a non-constant exponent')
                work[o[0]] = _out(*_pow(work[i[0]], constants[i[1]]))
            elif op in UNARY:
                work[o[0]] = _out(*UNARY[op](work[i[0]]))
            else:
                work[o[0]] = _out(*BINARY[op](work[i[0]], work[i[1]]))
            if op != ca.OP_CONST:
                constants.pop(o[0], None)
        return out_lo, out_hi
