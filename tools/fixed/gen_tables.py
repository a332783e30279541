#!/usr/bin/env python3
"""Print the constant tables of firmware/core/src/fixed.c (docs/fixed-point.md).

    python3 tools/fixed/gen_tables.py

- the quarter-wave sine table: round(sin(k pi / 256) * 2^31), k = 0..128 (unsigned Q1.31: half
  an output LSB more precise than the Q2.30 results);
- the CORDIC arctangents: round(atan(2^-i) / (2 pi) * 2^40), i = 0..35 (2^40 units per turn);
- the CORDIC gain is not needed (atan2 only uses the angle).
Computed with 60 significant digits (decimal arithmetic, Taylor series), so every rounding is the
exact one; tests/unit/test_fixed.c checks each entry against libm again.
"""

from __future__ import annotations

from decimal import Decimal, getcontext

getcontext().prec = 60


def pi() -> Decimal:
    # Machin: pi = 16 atan(1/5) - 4 atan(1/239)
    return 16 * atan_small(Decimal(1) / 5) - 4 * atan_small(Decimal(1) / 239)


def atan_small(x: Decimal) -> Decimal:
    """atan(x) for |x| <= 1/2 by its Taylor series; atan(1) is pi/4 (handled by the caller)."""
    s, t, k = Decimal(0), x, 0
    while True:
        term = t / (2 * k + 1)
        if abs(term) < Decimal(10) ** -58:
            return s
        s += term if k % 2 == 0 else -term
        t *= x * x
        k += 1


def sin(x: Decimal) -> Decimal:
    s, t, k = Decimal(0), x, 1
    while abs(t) > Decimal(10) ** -58:
        s += t
        t = -t * x * x / ((k + 1) * (k + 2))
        k += 2
    return s


def rnd(x: Decimal) -> int:
    return int(x.to_integral_value(rounding="ROUND_HALF_UP")) if x >= 0 else -rnd(-x)


def main() -> None:
    p = pi()
    tab = [rnd(sin(k * p / 256) * 2**31) for k in range(129)]
    print("/* round(sin(k pi / 256) * 2^31), k = 0..128 (tools/fixed/gen_tables.py) */")
    for i in range(0, 129, 8):
        print("    " + ", ".join(f"{v}u" for v in tab[i : i + 8]) + ",")
    print("/* round(atan(2^-i) / (2 pi) * 2^40), i = 0..35 (tools/fixed/gen_tables.py) */")
    at = [
        rnd((p / 4 if i == 0 else atan_small(Decimal(2) ** -i)) / (2 * p) * 2**40)
        for i in range(36)
    ]
    for i in range(0, 36, 4):
        print("    " + ", ".join(f"{v}" for v in at[i : i + 4]) + ",")
    print(f"/* 2 pi * 2^28 = {rnd(2 * p * 2**28)} */")


if __name__ == "__main__":
    main()
