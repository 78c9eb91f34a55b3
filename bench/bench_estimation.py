"""Batch reconstruction in C++ (freewrist.reconstruct) against NumPy, in the same run.

    python bench/bench_estimation.py [--samples 1000000] [--numpy-samples 20000] [--json FILE]

For each estimator it times:
  * the bound C++ batch call on N samples (conversions included), samples/s;
  * the independent NumPy re-implementation of the tests
    (tests/python/reference_estimators.py: same guards, same statuses), samples/s;
  * for Broyden and ALAM also the bare loop of the paper's Algorithms 2 and 1
    in NumPy (no screening, no guard: the fastest honest NumPy baseline; on
    these random steps ALAM's guard triggers, so only Broyden's is checked equal);
and prints the ratio C++ / NumPy. The NumPy loops are timed on fewer samples
(they are per-sample Python loops); rates are per sample, so they compare.
Also: the cost of one bound update() call from Python (what a per-sample
Python loop over the C++ estimator would pay).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import freewrist as fw

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import reference_estimators as ref  # noqa: E402

J_INIT = np.asarray(fw.PAPER_J_INIT)
J_TRUE = np.array([[-0.22, 0.02, -0.03], [0.01, 1.0, 0.02], [-0.025, 0.01, -0.31]])


def make_log(n, seed=0):
    rng = np.random.default_rng(seed)
    W = np.cumsum(rng.normal(scale=1e-3, size=(n, 3)), axis=0)
    T = W @ J_TRUE.T + [0.0, 0.25, 0.0] + 1e-5 * rng.normal(size=(n, 3))
    return W, T


def best_of(fn, repeats: int = 3) -> float:
    """The shortest of `repeats` wall times of fn(), s (bench/report.py uses it too)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def algorithm_2_loop(W, T, J_init, r_eps=1e-4, alpha=0.5):
    """The paper's Algorithm 2, bare, in NumPy."""
    J = J_init.copy()
    T_rec = np.empty_like(T)
    T_rec[0] = T[0]
    dW_all = np.diff(W, axis=0)
    dT_all = np.diff(T, axis=0)
    for k in range(1, len(W)):
        dW, dT = dW_all[k - 1], dT_all[k - 1]
        nsq = dW @ dW
        if nsq >= r_eps * r_eps:
            J = J + alpha * np.outer(dT - J @ dW, dW) / nsq
        T_rec[k] = T_rec[k - 1] + J @ dW
    return T_rec


def algorithm_1_loop(W, T, J_init, r_eps=1e-4, lam=0.6):
    """The paper's Algorithm 1, bare, in NumPy."""
    Jxx, Jzz = J_init[0, 0], J_init[2, 2]
    T_rec = np.empty_like(T)
    T_rec[0] = T[0]
    dW_all = np.diff(W, axis=0)
    dT_all = np.diff(T, axis=0)
    for k in range(1, len(W)):
        dW, dT = dW_all[k - 1], dT_all[k - 1]
        if dW @ dW >= r_eps * r_eps:
            Jxx = (1 - lam) * Jxx + lam * dT[0] / dW[0]
            Jzz = (1 - lam) * Jzz + lam * dT[2] / dW[2]
        T_rec[k] = T_rec[k - 1] + np.array([Jxx * dW[0], dW[1], Jzz * dW[2]])
    return T_rec


ESTIMATORS = {
    "fixed": (lambda: fw.FixedEstimator(J_INIT), lambda: ref.RefFixed(J_INIT), None),
    "alam": (lambda: fw.AdaptiveLeverArmEstimator(J_INIT), lambda: ref.RefAlam(J_INIT), algorithm_1_loop),
    "broyden": (lambda: fw.BroydenEstimator(J_INIT), lambda: ref.RefBroyden(J_INIT), algorithm_2_loop),
    "rls": (lambda: fw.RlsEstimator(J_INIT), lambda: ref.RefRls(J_INIT), None),
    "kalman": (lambda: fw.KalmanEstimator(J_INIT), lambda: ref.RefKalman(J_INIT), None),
    "leaky-broyden": (lambda: fw.LeakyBroydenEstimator(J_INIT), lambda: ref.RefLeakyBroyden(J_INIT), None),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=1_000_000, help="samples for the C++ batch call")
    parser.add_argument("--numpy-samples", type=int, default=20_000, help="samples for the NumPy loops")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = parser.parse_args(argv)

    W, T = make_log(args.samples)
    Wn, Tn = W[: args.numpy_samples], T[: args.numpy_samples]
    rows = {}
    print(f"freewrist batch reconstruction: C++ on {args.samples} samples, NumPy on {args.numpy_samples}")
    print(f"{'estimator':<14} {'C++ samples/s':>14} {'NumPy ref /s':>13} {'ratio':>8} {'bare NumPy /s':>14} {'ratio':>8}")
    for name, (make, make_ref, bare) in ESTIMATORS.items():
        estimator = make()
        t_cpp = best_of(lambda: fw.reconstruct(estimator, W, T), args.repeats)
        t_ref = best_of(lambda: ref.reconstruct(make_ref(), Wn, Tn), 1)
        cpp_rate = args.samples / t_cpp
        ref_rate = args.numpy_samples / t_ref
        row = {"cpp_samples_per_s": cpp_rate, "numpy_reference_samples_per_s": ref_rate, "ratio": cpp_rate / ref_rate}
        line = f"{name:<14} {cpp_rate:14.3e} {ref_rate:13.3e} {cpp_rate / ref_rate:8.0f}"
        if bare is not None:
            t_bare = best_of(lambda: bare(Wn, Tn, J_INIT), 1)
            bare_rate = args.numpy_samples / t_bare
            row.update({"numpy_bare_samples_per_s": bare_rate, "ratio_bare": cpp_rate / bare_rate})
            line += f" {bare_rate:14.3e} {cpp_rate / bare_rate:8.0f}"
            if name == "broyden":  # no guard triggers on these data: the bare loop is the same estimator
                check = fw.reconstruct(make(), Wn, Tn).T_rec
                assert np.allclose(check, bare(Wn, Tn, J_INIT), atol=1e-9), name
        rows[name] = row
        print(line)

    broyden = fw.BroydenEstimator(J_INIT)
    dW = np.diff(Wn, axis=0)[:20000]
    dT = np.diff(Tn, axis=0)[:20000]
    t_call = best_of(lambda: [broyden.update(a, b) for a, b in zip(dW, dT)], args.repeats) / len(dW)
    rows["python_update_call_ns"] = t_call * 1e9
    print(f"one bound BroydenEstimator.update() call from Python: {t_call * 1e9:.0f} ns"
          " (the C++ update itself: see bench_estimation)")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
