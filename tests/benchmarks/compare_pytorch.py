#!/usr/bin/python3
"""pgnn against PyTorch, side by side in one run (see compare_pytorch.sh).

Same network (4-30-30-1, tanh, no output bias, pgnn's Glorot initial weights), same loss
(N/B sum eps^2 + lambda ||U1^T g||^2 with pgnn's U1), same optimizer (Adam, lr 1e-3, betas 0.9/0.999,
eps 1e-8, network and scaled physical parameters jointly, steps projected off the free directions,
m, J, d kept >= 0), batch 256, and the same 50,000-sample roll-axis record, split and standardised
inputs (written by `bench_training --dump`). PyTorch runs float64 on one thread
(torch.set_num_threads(1)); its OP reference is the naive exact regularizer that recomputes
U1^T g over all N training samples every step. pgnn figures come from the bench programs' JSON
lines. Prints one ratio table; exits 0 with a message when torch cannot be imported.

--seeds K (K > 1): also the lambda = 0 time to early stop for seeds 1..K on both sides. pgnn's
seed s sets its Glorot initial weights (params0_s<s>.bin, which the PyTorch run starts from) and
its minibatch shuffle; the PyTorch run shuffles with torch.Generator().manual_seed(s). Prints a
per-seed table (validation loss and time of each side), the medians, the ratio of the median
times and whether pgnn's median validation loss is <= PyTorch's. It also recomputes, with the
PyTorch validation loss below, the loss of pgnn's final parameters of every seed (final_s<s>.bin)
and prints the largest relative difference from pgnn's own figure: both sides must compute it the
same way (mean squared residual u - f_M(zeta) - g over the same validation rows, f_M at the
current zeta). --seeds-only: only that comparison (no latency, step or default early-stop runs,
in particular not the budget-capped lambda = 0.1 PyTorch run). --same-shuffle (control): the
PyTorch seed runs draw exactly pgnn's minibatches (train_pgnn's SplitMix64 shuffle, batches
running on across epoch ends) instead of torch.randperm, so both sides follow the same trajectory
up to rounding and only the time differs; drawing the batches is not counted in PyTorch's time.
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time


def run_json(cmd):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [json.loads(l) for l in out.splitlines() if l.startswith("{")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", default="build/tests/benchmarks")
    ap.add_argument("--quick", action="store_true", help="fewer calls and steps; early-stop runs capped at 60 s")
    ap.add_argument("--budget-s", type=float, default=600.0,
                    help="wall-time cap per PyTorch early-stop run; a capped run is reported as a lower bound")
    ap.add_argument("--seeds", type=int, default=1,
                    help="K > 1: also compare the lambda = 0 early-stop runs for seeds 1..K (initial weights and shuffle)")
    ap.add_argument("--seeds-only", action="store_true",
                    help="run only the multi-seed lambda = 0 comparison (skips latency, step and default early-stop runs)")
    ap.add_argument("--same-shuffle", action="store_true",
                    help="control: the PyTorch seed runs use pgnn's own minibatch sequence (SplitMix64) instead of torch.randperm")
    a = ap.parse_args()
    if a.seeds < 1:
        ap.error("--seeds must be >= 1")
    multi = a.seeds > 1 or a.seeds_only
    try:
        import numpy as np
        import torch
    except Exception as e:  # noqa: BLE001
        print(f"compare_pytorch: PyTorch is not importable with {sys.executable} ({e}).")
        print("Install Debian's python3-torch (apt-get install python3-torch) to run the comparison. Nothing compared.")
        return 0
    torch.set_num_threads(1)
    budget = min(a.budget_s, 60.0) if a.quick else a.budget_s
    for b in (("bench_training",) if a.seeds_only else ("bench_realtime", "bench_training")):
        if not os.access(os.path.join(a.bin_dir, b), os.X_OK):
            print(f"compare_pytorch: {a.bin_dir}/{b} not found; build the benchmarks first (PGNN_BUILD_BENCHMARKS=ON).")
            return 1
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "unknown CPU")
    print(f"compare_pytorch: {cpu}, {os.cpu_count()} logical CPUs; torch {torch.__version__}, 1 thread")

    # ---- pgnn -------------------------------------------------------------------------------
    if not a.seeds_only:
        rt = run_json([os.path.join(a.bin_dir, "bench_realtime"), "--json"] + (["--calls=200000", "--reps=1"] if a.quick else []))
        lat = {(r["variant"], r["scalar"]): r for r in rt}
    d = tempfile.mkdtemp(prefix="pgnn-compare-")
    tr = run_json([os.path.join(a.bin_dir, "bench_training"), "--json", f"--dump={d}"] +
                  ([f"--seeds={a.seeds}"] if a.seeds > 1 else []) + (["--seeds-only"] if a.seeds_only else []))
    if not a.seeds_only:
        step = next(r for r in tr if r["bench"] == "train_step")
        stop = {r["mode"]: r for r in tr if r["bench"] == "train_to_stop"}
    pg_seed = {r["seed"]: r for r in tr if r["bench"] == "train_to_stop_seed"}

    # ---- the problem, as pgnn trained it ----------------------------------------------------
    meta = json.load(open(os.path.join(d, "meta.json")))
    ld = lambda n, shape: np.fromfile(os.path.join(d, n), dtype="<f8").reshape(shape)  # noqa: E731
    nt, nv = meta["n_train"], meta["n_val"]
    Xtr, utr = ld("train_X.bin", (nt, 7)), ld("train_u.bin", (nt,))
    Xva, uva = ld("val_X.bin", (nv, 7)), ld("val_u.bin", (nv,))
    U1 = torch.from_numpy(ld("U1.bin", (nt, meta["rank"])).copy())
    p0 = ld("params0.bin", (-1,))
    nullD = torch.from_numpy(ld("nullD.bin", (meta["nullity"], 5)).T.copy()) if meta["nullity"] > 0 else None
    dt = torch.float64
    T, u = torch.from_numpy(Xtr[:, :4].copy()), torch.from_numpy(utr.copy())
    qtr = torch.from_numpy(Xtr[:, 4:7].copy())
    Tv, uv, qv = torch.from_numpy(Xva[:, :4].copy()), torch.from_numpy(uva.copy()), torch.from_numpy(Xva[:, 4:7].copy())
    zeta0, zscale = torch.tensor(meta["zeta0"], dtype=dt), torch.tensor(meta["zscale"], dtype=dt)
    gc = meta["gravity"] * math.cos(meta["phi"])

    def make_net(dtype=dt, p0=p0):
        net = torch.nn.Sequential(torch.nn.Linear(4, 30), torch.nn.Tanh(), torch.nn.Linear(30, 30), torch.nn.Tanh(),
                                  torch.nn.Linear(30, 1, bias=False)).to(dtype)
        o = 0
        with torch.no_grad():
            for lin, (r, c) in ((net[0], (30, 4)), (net[2], (30, 30))):
                lin.weight.copy_(torch.from_numpy(p0[o:o + r * c].reshape(c, r).T.copy()))
                o += r * c
                lin.bias.copy_(torch.from_numpy(p0[o:o + r].copy()))
                o += r
            net[4].weight.copy_(torch.from_numpy(p0[o:o + 30].reshape(1, 30).copy()))
        return net

    def f_M(delta, q):  # roll-axis model, zeta = zeta0 + zscale * delta = [m, J, d, y, z]
        z = zeta0 + zscale * delta
        m, J, dd, y, zz = z[0], z[1], z[2], z[3], z[4]
        th, thd, thdd = q[:, 0], q[:, 1], q[:, 2]
        return m * ((y * y + zz * zz) * thdd + gc * (y * torch.cos(th) - zz * torch.sin(th))) + J * thdd + dd * thd

    lo = -zeta0[:3] / zscale[:3]

    def residual(net, delta, q, Tin, uin):  # u - f_M(zeta) - g, zeta at the current delta
        return uin - f_M(delta, q) - net(Tin).squeeze(1)

    def trainer(lam, p0=p0):
        net = make_net(p0=p0)
        delta = torch.zeros(5, dtype=dt, requires_grad=True)
        opt = torch.optim.Adam(list(net.parameters()) + [delta], lr=meta["lr"], betas=(meta["beta1"], meta["beta2"]), eps=meta["eps"])
        B, N = meta["batch"], nt
        c = N / B

        def step(idx):
            opt.zero_grad(set_to_none=True)
            g = net(T[idx]).squeeze(1)
            eps = u[idx] - f_M(delta, qtr[idx]) - g
            J = c * (eps * eps).sum()
            if lam > 0:  # naive exact OP term: U1^T g over all N training samples, every step
                s = U1.t() @ net(T).squeeze(1)
                J = J + lam * (s * s).sum()
            J.backward()
            d0 = delta.detach().clone()
            opt.step()
            with torch.no_grad():
                if nullD is not None:
                    sd = delta - d0
                    delta.copy_(d0 + sd - nullD @ (nullD.t() @ sd))
                delta[:3] = torch.maximum(delta[:3], lo)
            return J

        def val():
            with torch.no_grad():
                r = residual(net, delta, qv, Tv, uv)
                return float((r * r).mean())

        return net, delta, step, val

    # ---- PyTorch: latency at batch 1 (network alone) ----------------------------------------
    def torch_latency(dtype, calls):
        net = make_net(dtype)
        xs = torch.from_numpy(Xtr[:1000, :4].copy()).to(dtype)
        ts = []
        with torch.no_grad():
            for k in range(calls):
                x = xs[k % 1000:k % 1000 + 1]
                t0 = time.perf_counter_ns()
                net(x)
                ts.append(time.perf_counter_ns() - t0)
        ts.sort()
        return ts[len(ts) // 2], ts[int(0.999 * len(ts))]

    if not a.seeds_only:
        calls = 5000 if a.quick else 50000
        pt_lat = {s: torch_latency(t, calls) for s, t in (("double", torch.float64), ("float", torch.float32))}

    # ---- PyTorch: training steps --------------------------------------------------------------
    def torch_steps(lam, n):
        _, _, step, _ = trainer(lam)
        g = torch.Generator().manual_seed(1)
        perm = torch.randperm(nt, generator=g)
        for i in range(min(5, n)):
            step(perm[i * 256:(i + 1) * 256])
        ts = []
        for i in range(n):
            j = (i * 256) % (nt - 256)
            t0 = time.perf_counter()
            step(perm[j:j + 256])
            ts.append(time.perf_counter() - t0)
        ts.sort()
        return ts[len(ts) // 2]

    if not a.seeds_only:
        pt_ls = torch_steps(0.0, 100 if a.quick else 500)
        pt_op = torch_steps(0.1, 5 if a.quick else 20)

    # ---- PyTorch: time to early stop ------------------------------------------------------------
    def torch_to_stop(lam, seed=1, p0=p0, same_shuffle=False, max_it=None):
        net, delta, step, val = trainer(lam, p0)
        B = meta["batch"]
        epoch = (nt + B - 1) // B
        g = torch.Generator().manual_seed(seed)
        pg_batches = PgnnBatches(nt, B, seed) if same_shuffle else None
        best, bad, it, perm, cur = val(), 0, 0, None, nt
        t0 = time.perf_counter()
        capped = False
        while True:
            if pg_batches is not None:
                idx = pg_batches.next()
            else:
                if cur + B > nt or perm is None:
                    perm, cur = torch.randperm(nt, generator=g), 0
                idx = perm[cur:cur + B]
                cur += B
            it += 1
            step(idx)
            if it % epoch == 0 or it == max_it:
                v = val()
                if v < best:
                    best, bad = v, 0
                else:
                    bad += 1
                if bad >= meta["patience"] or it == max_it:
                    break
            if time.perf_counter() - t0 > budget:
                capped = True
                best = min(best, val())
                break
        secs = time.perf_counter() - t0 - (pg_batches.seconds if pg_batches is not None else 0.0)
        return secs, it, best, capped

    if a.seeds_only:
        seed_table(a.seeds, pg_seed, torch_to_stop, ld, make_net, residual, qv, Tv, uv, zeta0, zscale, budget, a.same_shuffle)
        print(f"(problem files in {d})")
        return 0
    pt_stop = {"lambda0": torch_to_stop(0.0), "lambda0.1": torch_to_stop(0.1)}

    # ---- table ----------------------------------------------------------------------------------
    rows = []
    for s in ("double", "float"):
        med, p999 = pt_lat[s]
        ff = lat[("feedforward_fixed", s)]
        for v, what in (("feedforward_fixed", "whole feedforward, FixedMlp"), ("feedforward_dynamic", "whole feedforward, MlpEvaluator"),
                        ("net_fixed", "network alone, FixedMlp"), ("net_dynamic", "network alone, MlpEvaluator"),
                        ("net_handwritten", "network alone, hand-written Eigen")):
            r = lat[(v, s)]
            rows.append((f"latency {s}: {what} (p99.9 {r['p999_ns']:.0f} ns)", f"{med:.0f} ns (net, batch 1)",
                         f"{r['median_ns']:.0f} ns", med / r["median_ns"]))
        del ff, p999
    rows.append(("train step, batch 256, lambda=0", f"{1e6 * pt_ls:.0f} us", f"{1e6 * step['ls_s']:.0f} us", pt_ls / step["ls_s"]))
    rows.append(("train step, lambda=0.1 (torch exact | pgnn cached)", f"{1e6 * pt_op:.0f} us", f"{1e6 * step['op_cached_s']:.0f} us",
                 pt_op / step["op_cached_s"]))
    if step["op_exact_s"] > 0:
        rows.append(("train step, lambda=0.1 (both exact)", f"{1e6 * pt_op:.0f} us", f"{1e6 * step['op_exact_s']:.0f} us",
                     pt_op / step["op_exact_s"]))
    for mode, pm in (("lambda0", "lambda0"), ("lambda0.1", "lambda0.1_cached")):
        secs, it, best, capped = pt_stop[mode]
        p = stop[pm]
        tag = ">= " if capped else ""
        rows.append((f"time to early stop {mode} (val loss torch {best:.3e} | pgnn {p['val_loss']:.3e})",
                     f"{tag}{secs:.1f} s ({it} it)", f"{p['seconds']:.2f} s ({p['iterations']} it)",
                     secs / p["seconds"]))
    w = max(len(r[0]) for r in rows)
    print(f"{'figure':<{w}}  {'PyTorch':>24}  {'pgnn':>20}  {'PyTorch/pgnn':>12}")
    for name, t, p, ratio in rows:
        print(f"{name:<{w}}  {t:>24}  {p:>20}  {ratio:>11.1f}x")
    print(f"OP cost ratio in pgnn (cached OP step / plain LS step): {step['op_cached_s'] / step['ls_s']:.2f}")
    if any(v[3] for v in pt_stop.values()):
        print(f"'>=': the PyTorch run was stopped at the {budget:.0f} s budget before early stopping; the ratio is a lower bound.")
    if multi:
        seed_table(a.seeds, pg_seed, torch_to_stop, ld, make_net, residual, qv, Tv, uv, zeta0, zscale, budget, a.same_shuffle)
    print(f"(problem files in {d})")
    return 0


class PgnnBatches:
    """train_pgnn's minibatches: SplitMix64(seed ^ 0x5DEECE66D) Fisher-Yates shuffles of the training
    positions, batches running on across epoch ends. `seconds` is the time spent drawing them."""
    M = (1 << 64) - 1

    def __init__(self, n, B, seed):
        import numpy as np
        self.np, self.n, self.B = np, n, B
        self.s = (seed ^ 0x5DEECE66D) & self.M
        self.perm, self.cur, self.seconds = list(range(n)), n, 0.0

    def _shuffle(self):
        np, n = self.np, self.n
        with np.errstate(over="ignore"):  # SplitMix64 is counter-based: draw the n - 1 numbers at once
            z = np.uint64(self.s) + np.arange(1, n, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)
            z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            z = z ^ (z >> np.uint64(31))
        self.s = (self.s + (n - 1) * 0x9E3779B97F4A7C15) & self.M
        j = (z % np.arange(n, 1, -1, dtype=np.uint64)).tolist()  # below(i) for i = n, n-1, ..., 2
        p = self.perm
        for k, i in enumerate(range(n, 1, -1)):
            p[i - 1], p[j[k]] = p[j[k]], p[i - 1]

    def next(self):
        import torch
        t0 = time.perf_counter()
        out = []
        while len(out) < self.B:
            if self.cur >= self.n:
                self._shuffle()
                self.cur = 0
            take = min(self.B - len(out), self.n - self.cur)
            out += self.perm[self.cur:self.cur + take]
            self.cur += take
        idx = torch.tensor(out, dtype=torch.long)
        self.seconds += time.perf_counter() - t0
        return idx


def seed_table(K, pg, torch_to_stop, ld, make_net, residual, qv, Tv, uv, zeta0, zscale, budget, same_shuffle=False):
    """lambda = 0 to early stop for seeds 1..K on both sides, one row per seed, then the medians."""
    import torch
    rows, worst = [], 0.0
    print(f"lambda = 0, time to early stop, seeds 1..{K} (seed: initial weights and shuffle on both sides"
          + ("; PyTorch draws pgnn's minibatches, --same-shuffle)" if same_shuffle else ")"))
    hdr = f"{'seed':>4}  {'val loss PyTorch':>16}  {'val loss pgnn':>13}  {'PyTorch s (it)':>18}  {'pgnn s (it)':>16}  {'PyTorch/pgnn':>12}"
    print(hdr)
    for s in range(1, K + 1):
        p = pg[s]
        secs, it, best, capped = torch_to_stop(0.0, s, ld(f"params0_s{s}.bin", (-1,)) if K > 1 else ld("params0.bin", (-1,)), same_shuffle,
                                               300 if os.environ.get("PGNN_BENCH_SMOKE") else 100000)  # bench_training's cap
        # pgnn's final parameters through the PyTorch validation loss: must give pgnn's own figure.
        w = ld(f"final_s{s}.bin", (-1,))
        net = make_net(p0=w[:-5])
        delta = (torch.from_numpy(w[-5:].copy()) - zeta0) / zscale
        with torch.no_grad():
            r = residual(net, delta, qv, Tv, uv)
            v_check = float((r * r).mean())
        worst = max(worst, abs(v_check - p["val_loss"]) / p["val_loss"])
        rows.append((s, best, p["val_loss"], secs, it, capped, p["seconds"], p["iterations"]))
        tag = ">=" if capped else ""
        print(f"{s:>4}  {best:>16.4e}  {p['val_loss']:>13.4e}  {tag + f'{secs:.2f} ({it})':>18}  "
              f"{p['seconds']:>9.2f} ({p['iterations']})  {secs / p['seconds']:>11.1f}x", flush=True)
    med = lambda i: statistics.median(r[i] for r in rows)  # noqa: E731
    mt_pt, mt_pg, mv_pt, mv_pg = med(3), med(6), med(1), med(2)
    print(f"{'med':>4}  {mv_pt:>16.4e}  {mv_pg:>13.4e}  {f'{mt_pt:.2f} ({med(4):.0f})':>18}  {mt_pg:>9.2f} ({med(7):.0f})  "
          f"{mt_pt / mt_pg:>11.1f}x")
    lo_hi = lambda i: (min(r[i] for r in rows), max(r[i] for r in rows))  # noqa: E731
    print(f"min-max: val loss PyTorch {lo_hi(1)[0]:.4e}-{lo_hi(1)[1]:.4e}, pgnn {lo_hi(2)[0]:.4e}-{lo_hi(2)[1]:.4e}; "
          f"time PyTorch {lo_hi(3)[0]:.2f}-{lo_hi(3)[1]:.2f} s, pgnn {lo_hi(6)[0]:.2f}-{lo_hi(6)[1]:.2f} s")
    wins = sum(r[2] <= r[1] for r in rows)
    print(f"ratio of median times PyTorch/pgnn: {mt_pt / mt_pg:.1f}x; pgnn median val loss <= PyTorch median: "
          f"{'yes' if mv_pg <= mv_pt else 'no'} ({mv_pg:.4e} vs {mv_pt:.4e}; pgnn <= PyTorch in {wins} of {K} seeds)")
    print(f"validation loss check: pgnn's final parameters through the PyTorch validation loss differ from pgnn's own "
          f"figure by at most {worst:.1e} (relative; pgnn prints 7 digits)")
    if same_shuffle:
        dv = max(abs(r[1] - r[2]) / r[2] for r in rows)
        print(f"same minibatches on both sides: the validation losses differ by at most {dv:.1e} (relative), rounding only")
    if any(r[5] for r in rows):
        print(f"'>=': the PyTorch run was stopped at the {budget:.0f} s budget before early stopping.")


if __name__ == "__main__":
    sys.exit(main())
