#!/usr/bin/env python3
"""scipy SLSQP on the static-optimisation frames of crates/myodyn-optim/benches/static_opt.rs
(Σ a² + 1e4 Σ r², C a + r = M, 0 <= a <= 1). Prints frames per second for 7 and 50 muscles."""
import time

import numpy as np
from scipy.optimize import minimize


def frames(muscles, count):
    out = []
    for f in range(count):
        c = np.array([[40.0 * np.sin(0.3 * i + 1.7 * j + 0.01 * f) + 10.0 for i in range(muscles)] for j in range(2)])
        m = np.array([20.0 + 10.0 * np.sin(0.05 * f), 5.0 * np.cos(0.03 * f)])
        out.append((c, m))
    return out


for muscles in (7, 50):
    problems = frames(muscles, 200)
    start = time.perf_counter()
    for c, m in problems:
        n = muscles + 2
        fun = lambda x: np.sum(x[:muscles] ** 2) + 1e4 * np.sum(x[muscles:] ** 2)
        jac = lambda x: np.concatenate([2 * x[:muscles], 2e4 * x[muscles:]])
        cons = {"type": "eq", "fun": lambda x, c=c, m=m: c @ x[:muscles] + x[muscles:] - m, "jac": lambda x, c=c: np.hstack([c, np.eye(2)])}
        bounds = [(0, 1)] * muscles + [(None, None)] * 2
        minimize(fun, np.full(n, 0.1), jac=jac, bounds=bounds, constraints=[cons], method="SLSQP", options={"ftol": 1e-10, "maxiter": 500})
    elapsed = time.perf_counter() - start
    print(f"scipy_slsqp_{muscles}_muscles_frames_per_second {len(problems) / elapsed:.1f}")
