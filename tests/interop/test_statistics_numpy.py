"""The SQL statistics against an independent implementation: NumPy's own generator and the authors' formulas.

`sstg sql` must give, bit for bit, what the authors' Python gives for the same seed and value order.
"""

import math

import numpy as np


def authors_bootstrap_ci(values, seed, n_boot):
    # sstg_bench/experiments.py: bootstrap_ci
    rng = np.random.default_rng(seed)
    a = np.asarray(values, dtype=float)
    means = rng.choice(a, (n_boot, len(a)), replace=True).mean(axis=1)
    return np.quantile(means, [0.025, 0.975]).tolist()


def authors_wilson(s, n, z=1.96):
    p = s / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return [max(0.0, c - h), min(1.0, c + h)]


def authors_mcnemar(g, l):
    n = g + l
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(min(g, l) + 1)) / 2**n)


def test_bootstrap_matches_numpy_bit_for_bit(sql):
    rng = np.random.default_rng(11)
    values = rng.random(57).round(6).tolist()
    rows = ", ".join(f"({v!r}, {i})" for i, v in enumerate(values))
    got = sql(f"SELECT bootstrap_lo(x, 3, 4000, k) AS lo, bootstrap_hi(x, 3, 4000, k) AS hi FROM (VALUES {rows}) AS t(x, k)")[0]
    assert [got["lo"], got["hi"]] == authors_bootstrap_ci(values, 3, 4000)


def test_wilson_and_mcnemar_match_the_authors_formulas(sql):
    cases = [(926, 1000), (0, 7), (7, 7), (123, 456)]
    for s, n in cases:
        got = sql(f"SELECT wilson_lo({s}, {n}) AS lo, wilson_hi({s}, {n}) AS hi")[0]
        lo, hi = authors_wilson(s, n)
        assert abs(got["lo"] - lo) < 1e-15 and abs(got["hi"] - hi) < 1e-15
    for g, l in [(93, 8), (28, 22), (113, 22), (400, 350)]:
        got = sql(f"SELECT mcnemar_p({g}, {l}) AS p")[0]["p"]
        assert math.isclose(got, authors_mcnemar(g, l), rel_tol=1e-12)
