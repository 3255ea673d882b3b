#!/usr/bin/python3
"""Times scipy.sparse.linalg.eigsh on the K, M matrices written by bench_bake.

    bench_scipy_eigsh.py --dir DIR [--repeat 3] [--json OUT] NAME:K [NAME:K ...]

reads DIR/NAME_K.mtx and DIR/NAME_M.mtx (Matrix Market) and solves
K x = lambda M x for the K lowest eigenpairs by shift-invert,
eigsh(K, k, M, sigma=-1e-6 * mean(diag K) / mean(diag M), which='LM'),
the same negative shift bench_bake's library uses (the free-floating K is
singular). Reading the files is not timed; each eigsh call (which includes
scipy's sparse LU of K - sigma M) is. Prints a line per case and writes a JSON
object {NAME: {"median_s", "runs_s", "n", "nnz_K", "k", "eigenvalues"}}.
Run with /usr/bin/python3 (numpy + scipy).
"""
import argparse
import json
import statistics
import sys
import time

import numpy as np
import scipy
import scipy.io
import scipy.sparse as sp
import scipy.sparse.linalg as sla


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", required=True)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    ap.add_argument("cases", nargs="+", help="NAME:K")
    args = ap.parse_args()

    out = {}
    for case in args.cases:
        name, k = case.rsplit(":", 1)
        k = int(k)
        K = sp.csc_matrix(scipy.io.mmread(f"{args.dir}/{name}_K.mtx"))
        M = sp.csc_matrix(scipy.io.mmread(f"{args.dir}/{name}_M.mtx"))
        sigma = -1e-6 * K.diagonal().mean() / M.diagonal().mean()
        runs, cpu = [], []
        vals = None
        for _ in range(max(1, args.repeat)):
            t0, c0 = time.perf_counter(), time.process_time()
            w, _v = sla.eigsh(K, k, M, sigma=sigma, which="LM")
            runs.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            vals = np.sort(w)
        med = statistics.median(runs)
        print(f"  scipy eigsh {name}: n {K.shape[0]}, nnz(K) {K.nnz}, k {k}: median {med:.3f} s "
              f"(runs {', '.join(f'{r:.3f}' for r in runs)}; CPU {statistics.median(cpu):.3f} s); lambda[6] {vals[6]:.6g}, lambda[-1] {vals[-1]:.6g}",
              file=sys.stderr)
        out[name] = {"median_s": med, "runs_s": runs, "cpu_median_s": statistics.median(cpu), "cpu_runs_s": cpu, "n": int(K.shape[0]), "nnz_K": int(K.nnz), "k": k,
                     "sigma": sigma, "eigenvalues": [float(x) for x in vals],
                     "scipy": scipy.__version__, "numpy": np.__version__}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
