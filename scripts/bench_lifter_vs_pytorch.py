#!/usr/bin/env python3
"""Lifter throughput: `tripose bench lifter` (LibTorch, C++) against the same
network in PyTorch (Debian's python3-torch), same batch, threads and timing.

The Python networks below are written from the same description as
src/tripose/learn/models.h (GRUA and the VideoPose3D TCN) and must have the
same parameter count as the C++ ones (checked). Timing method, both sides
(src/tripose/pipeline/bench.h): one fixed random batch x ~ N(0,1) of shape
(B, T, 17, 2) and target 0.3 N(0,1) (B, 17, 3);
  train: model.train(), Adam(lr 1e-3); a step = zero_grad, forward,
         root-relative MPJPE, backward, step; `warmup` untimed steps, then
         `iters` timed steps;
  infer: model.eval() under inference mode; `warmup` untimed batches, then
         `infer_iters` timed ones;
  samples/s = batch * timed steps / wall-clock seconds.
Threads, both sides: the OpenMP pool and the OpenBLAS pool are both set to
--threads. The C++ side does it with SetComputeThreads; torch.set_num_threads
does not reach Debian's OpenBLAS (pthreads), whose pool keeps one thread per
core, so the Python worker is started with OPENBLAS_NUM_THREADS=--threads
(--python-blas-unpinned leaves it out, to show the difference). Each side's
process CPU seconds over the timed phases are reported as "cores busy"
(CPU / wall): a "1 thread" side that keeps 2 cores busy is not 1 thread.
Work rate: model FLOPs per sample (GRU: 2*3H*(in+H) per layer and step, head:
2*in*out per linear; training counted as 3x the forward) times samples/s,
against single-precision GEMM measured here with numpy on the same OpenBLAS
and the same thread count (2048^2, the square case, and 64 x 1024 x 1024,
the shape of one gate block of a GRU step at batch 64).
Each round runs the C++ binary and then a fresh Python process (so that both
start cold and set their thread pools once); the table reports the median
over rounds and the ratio C++ / Python of the medians.

Usage: scripts/bench_lifter.sh [--model gru] [--hidden 1024] [--batch 64] [--threads 2] ...
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def build_models(torch, nn):
    class GruLifter(nn.Module):
        def __init__(self, hidden, fc, blocks=2, joints=17, layers=2):
            super().__init__()
            self.joints = joints
            self.gru = nn.GRU(joints * 2, hidden, layers, batch_first=True)
            self.fc_in = nn.Linear(2 * hidden, fc)
            self.blocks = nn.ModuleList([nn.Linear(fc, fc) for _ in range(2 * blocks)])
            self.fc_out = nn.Linear(fc, joints * 3)

        def forward(self, x):
            b, t = x.shape[0], x.shape[1]
            h = self.gru(x.reshape(b, t, -1))[0]
            y = torch.relu(self.fc_in(torch.cat([h.max(1)[0], h.mean(1)], 1)))
            for i in range(0, len(self.blocks), 2):
                y = y + torch.relu(self.blocks[i + 1](torch.relu(self.blocks[i](y))))
            return self.fc_out(y).view(b, self.joints, 3)

    class TcnLifter(nn.Module):
        def __init__(self, widths, channels, dropout=0.25, joints=17):
            super().__init__()
            self.joints = joints
            self.expand_conv = nn.Conv1d(joints * 2, channels, widths[0], bias=False)
            self.expand_bn = nn.BatchNorm1d(channels, momentum=0.1)
            convs, bns, self.pads = [], [], []
            d = widths[0]
            for w in widths[1:]:
                self.pads.append((w - 1) * d // 2)
                convs += [nn.Conv1d(channels, channels, w, dilation=d, bias=False),
                          nn.Conv1d(channels, channels, 1, bias=False)]
                bns += [nn.BatchNorm1d(channels, momentum=0.1), nn.BatchNorm1d(channels, momentum=0.1)]
                d *= w
            self.convs, self.bns = nn.ModuleList(convs), nn.ModuleList(bns)
            self.shrink = nn.Conv1d(channels, joints * 3, 1)
            self.drop = nn.Dropout(dropout)

        def forward(self, x):
            b, t = x.shape[0], x.shape[1]
            x = x.reshape(b, t, -1).permute(0, 2, 1)
            x = self.drop(torch.relu(self.expand_bn(self.expand_conv(x))))
            for k, pad in enumerate(self.pads):
                res = x[:, :, pad:x.shape[2] - pad]
                x = self.drop(torch.relu(self.bns[2 * k](self.convs[2 * k](x))))
                x = res + self.drop(torch.relu(self.bns[2 * k + 1](self.convs[2 * k + 1](x))))
            x = self.shrink(x)
            return x.permute(0, 2, 1).reshape(b, -1, self.joints, 3)[:, 0]

    return GruLifter, TcnLifter


def python_worker(a):
    """One Python measurement; prints one JSON line like `tripose bench lifter`."""
    import torch  # OPENBLAS_NUM_THREADS comes from the parent (run before this import)
    import torch.nn as nn
    torch.set_num_threads(a.threads)
    torch.set_num_interop_threads(a.threads)
    torch.manual_seed(a.seed)
    GruLifter, TcnLifter = build_models(torch, nn)
    if a.model == "tcn":
        widths, w = [], a.window
        while w > 1 and w % 3 == 0:
            widths.append(3)
            w //= 3
        assert w == 1 and widths, "the TCN needs a power-of-3 window"
        net, t, fc = TcnLifter(widths, a.hidden), a.window, 0
    else:
        fc = 1000 if a.hidden == 1024 else a.hidden
        t = 1 if a.model == "single" else a.window
        net = GruLifter(a.hidden, fc)
    x = torch.randn(a.batch, t, 17, 2)
    target = 0.3 * torch.randn(a.batch, 17, 3)

    def mpjpe(p, q):
        return torch.linalg.vector_norm((p - p[:, :1]) - (q - q[:, :1]), dim=-1).mean()

    net.train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)

    phases = [0.0, 0.0, 0.0]  # zero_grad + forward + loss, backward, Adam step

    def step():
        a0 = time.perf_counter()
        opt.zero_grad()
        loss = mpjpe(net(x), target)
        b0 = time.perf_counter()
        loss.backward()
        c0 = time.perf_counter()
        opt.step()
        d0 = time.perf_counter()
        phases[0] += b0 - a0
        phases[1] += c0 - b0
        phases[2] += d0 - c0
        return loss.item()

    first = None
    for _ in range(a.warmup):
        l = step()
        first = l if first is None else first
    phases[:] = [0.0, 0.0, 0.0]
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(a.iters):
        last = step()
        first = last if first is None else first
    train_s, train_cpu = time.perf_counter() - t0, time.process_time() - c0

    net.eval()
    with torch.inference_mode():
        for _ in range(a.warmup):
            y = net(x)
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(a.infer_iters):
            y = net(x)
        infer_s, infer_cpu = time.perf_counter() - t0, time.process_time() - c0
    assert y.shape[0] == a.batch
    print(json.dumps({
        "train_samples_per_s": a.batch * a.iters / train_s,
        "infer_samples_per_s": a.batch * a.infer_iters / infer_s,
        "model": a.model, "hidden": a.hidden, "fc_width": fc, "window": t, "batch": a.batch,
        "threads": a.threads, "parameters": sum(p.numel() for p in net.parameters()),
        "train_seconds": train_s, "infer_seconds": infer_s, "train_cpu_seconds": train_cpu,
        "infer_cpu_seconds": infer_cpu, "train_forward_seconds": phases[0], "train_backward_seconds": phases[1],
        "train_optimizer_seconds": phases[2], "first_loss": first, "last_loss": last,
        "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS", "unset"),
        "torch": torch.__version__}))


def forward_flops(model, hidden, fc, window, blocks=2, joints=17, layers=2):
    """Multiply-adds x 2 of one sample's forward pass (GEMM work only)."""
    if model == "tcn":
        return None
    t = 1 if model == "single" else window
    f, width_in = 0, 2 * joints
    for _ in range(layers):
        f += 2 * 3 * hidden * (width_in + hidden) * t
        width_in = hidden
    f += 2 * (2 * hidden * fc + 2 * blocks * fc * fc + fc * 3 * joints)
    return f


SGEMM = r"""
import json, sys, time
import numpy as np
out = {}
for name, (m, k, n, reps) in {"square_2048": (2048, 2048, 2048, 6), "gru_gate_64x1024x1024": (64, 1024, 1024, 150)}.items():
    a = np.random.rand(m, k).astype(np.float32); b = np.random.rand(k, n).astype(np.float32)
    for _ in range(3): a @ b
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(reps): a @ b
        best = max(best, 2.0 * m * k * n * reps / (time.perf_counter() - t0) / 1e9)
    out[name] = best
print(json.dumps(out))
"""


def cores_busy(res, phase):
    """Process CPU seconds / wall seconds of a timed phase (None if not reported)."""
    key = "%s_cpu_seconds" % phase
    return res[key] / res["%s_seconds" % phase] if key in res else None


def comparison_warnings(cpp, py, threads):
    """What makes the comparison unequal, in words: a side that kept more cores
    busy than --threads, or C++ fused paths that ran on fewer threads."""
    out = []
    for phase in ("train", "infer"):
        for name, side in (("C++", cpp), ("Python", py)):
            b = [cores_busy(x, phase) for x in side if cores_busy(x, phase) is not None]
            if b and statistics.median(b) > threads + 0.25:
                out.append("%s kept %.2f cores busy in %s with --threads %d: not a %d-thread figure" % (
                    name, statistics.median(b), phase, threads, threads))
    pf = [x["parallel_for_threads"] for x in cpp if x.get("parallel_for_threads") is not None]
    if pf and min(pf) < threads:
        out.append("the C++ fused paths ran on %d thread(s) of %d (parallel_for_threads): tripose's learning "
                   "layer was built without OpenMP" % (min(pf), threads))
    return out


def loadavg():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def run_json(cmd, env):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
    lines = [l for l in out.splitlines() if l.startswith("{")]
    if len(lines) != 1:
        raise RuntimeError("expected one JSON line from %s, got:\n%s" % (cmd, out))
    return json.loads(lines[0])


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tripose", default=None, help="the tripose binary (default: build-learn/tripose, build/tripose)")
    p.add_argument("--python", default="/usr/bin/python3", help="interpreter with Debian's python3-torch")
    p.add_argument("--model", default="gru", choices=["gru", "tcn", "single"])
    p.add_argument("--hidden", type=int, default=1024)
    p.add_argument("--window", type=int, default=27)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--iters", type=int, default=10)
    p.add_argument("--infer-iters", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rounds", type=int, default=3, help="alternating C++/Python rounds; medians are reported")
    p.add_argument("--cpp-reference", action="store_true",
                   help="also time the C++ reference path (torch::nn::GRU, plain head) each round")
    p.add_argument("--json", default=None, help="also write the results as JSON to this file")
    p.add_argument("--python-blas-unpinned", action="store_true",
                   help="start the Python worker without OPENBLAS_NUM_THREADS (OpenBLAS then keeps a thread per "
                        "core whatever torch.set_num_threads says): the unequal comparison, for reference")
    p.add_argument("--no-sgemm", action="store_true", help="skip the numpy sgemm measurement (run every round)")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.worker:
        python_worker(a)
        return 0

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    exe = a.tripose
    if exe is None:
        for cand in ("build-learn/tripose", "build/tripose"):
            if os.access(os.path.join(root, cand), os.X_OK):
                exe = os.path.join(root, cand)
                break
    if exe is None:
        sys.exit("bench_lifter_vs_pytorch: no tripose binary found; pass --tripose")
    common = ["--model", a.model, "--hidden", str(a.hidden), "--window", str(a.window), "--batch", str(a.batch),
              "--threads", str(a.threads), "--warmup", str(a.warmup), "--iters", str(a.iters),
              "--infer-iters", str(a.infer_iters), "--seed", str(a.seed)]
    env = dict(os.environ)
    py_env = dict(env)
    py_env.pop("OPENBLAS_NUM_THREADS", None)
    if not a.python_blas_unpinned:
        py_env["OPENBLAS_NUM_THREADS"] = str(a.threads)
    cpp, py, ref, loads, sgemms = [], [], [], [], []
    sg_env = dict(env)
    sg_env["OPENBLAS_NUM_THREADS"] = str(a.threads)

    busy = cores_busy

    for r in range(a.rounds):
        l0 = loadavg()
        cpp.append(run_json([exe, "bench", "lifter"] + common, env))
        if a.cpp_reference and a.model != "tcn":
            ref.append(run_json([exe, "bench", "lifter", "--reference"] + common, env))
        l1 = loadavg()
        py.append(run_json([a.python, os.path.abspath(__file__), "--worker"] + common, py_env))
        loads.append((l0, l1))
        if not a.no_sgemm:  # every round, beside the two sides: this machine's speed drifts
            sgemms.append(json.loads(subprocess.run([a.python, "-c", SGEMM], check=True, capture_output=True,
                                                    text=True, env=sg_env).stdout))
        print("round %d: C++ train %.1f infer %.1f (cores busy %.2f/%.2f, load %.2f) | Python train %.1f infer %.1f "
              "(cores busy %.2f/%.2f, load %.2f) samples/s" % (
                  r + 1, cpp[-1]["train_samples_per_s"], cpp[-1]["infer_samples_per_s"], busy(cpp[-1], "train"),
                  busy(cpp[-1], "infer"), l0, py[-1]["train_samples_per_s"], py[-1]["infer_samples_per_s"],
                  busy(py[-1], "train"), busy(py[-1], "infer"), l1), file=sys.stderr)
    sgemm = None
    if sgemms:
        sgemm = {k: statistics.median(x[k] for x in sgemms) for k in sgemms[0]}
    if cpp[0]["parameters"] != py[0]["parameters"]:
        sys.exit("bench_lifter_vs_pytorch: parameter counts differ: C++ %d, Python %d — not the same network"
                 % (cpp[0]["parameters"], py[0]["parameters"]))

    # Same seed, same module order and the same initialisers: both sides start
    # from the same weights and data, so the first losses agree.
    same_start = abs(cpp[0]["first_loss"] - py[0]["first_loss"]) < 1e-4 * max(1.0, abs(py[0]["first_loss"]))

    def med(rs, k):
        return statistics.median(x[k] for x in rs)

    rows = []
    for key, label, target in (("train_samples_per_s", "training samples/s", 1.0),
                               ("infer_samples_per_s", "inference samples/s", 1.2)):
        c, q = med(cpp, key), med(py, key)
        rows.append((label, c, q, c / q, target))
        if ref:
            rows.append((label.replace("samples/s", "(C++ ref)"), med(ref, key), q, med(ref, key) / q, None))
    print("lifter %s hidden %d window %d batch %d threads %d, %d parameters, %d rounds (medians)" % (
        a.model, a.hidden, cpp[0]["window"], a.batch, a.threads, cpp[0]["parameters"], a.rounds))
    print("C++: %s; BLAS: %s. Python: torch %s (%s)" % (cpp[0].get("torch", "?"), cpp[0].get("blas", "?"),
                                                       py[0]["torch"], a.python))
    print("first loss C++ %.6f, Python %.6f (%s); last loss C++ %.6f, Python %.6f" % (
        cpp[0]["first_loss"], py[0]["first_loss"], "same start" if same_start else "DIFFERENT start",
        cpp[0]["last_loss"], py[0]["last_loss"]))
    print("Python worker: OPENBLAS_NUM_THREADS=%s; load average before each side: %s" % (
        py[0].get("openblas_num_threads", "?"), ", ".join("C++ %.2f / Py %.2f" % l for l in loads)))
    print("| %-20s | %10s | %10s | %7s | %6s |" % ("", "C++", "Python", "ratio", "target"))
    print("|%s|%s|%s|%s|%s|" % ("-" * 22, "-" * 12, "-" * 12, "-" * 9, "-" * 8))
    for label, c, q, ratio, target in rows:
        print("| %-20s | %10.1f | %10.1f | %6.2fx | %6s |" % (label, c, q, ratio,
                                                            "%.1fx" % target if target else "-"))
    for phase in ("train", "infer"):
        bc = [busy(x, phase) for x in cpp if busy(x, phase) is not None]
        bp = [busy(x, phase) for x in py if busy(x, phase) is not None]
        if bc and bp:
            print("| %-20s | %10.2f | %10.2f | %7s | %6s |" % ("cores busy, " + phase, statistics.median(bc),
                                                              statistics.median(bp), "", "%d" % a.threads))
    if all("train_forward_seconds" in x for x in cpp + py):
        def split(side):
            return "/".join("%.0f" % (1000 * med(side, "train_%s_seconds" % k) / a.iters)
                            for k in ("forward", "backward", "optimizer"))
        print("training step, ms (forward+loss / backward / Adam): C++ %s, Python %s" % (split(cpp), split(py)))
    warnings = comparison_warnings(cpp, py, a.threads)
    for w in warnings:
        print("WARNING: " + w)
    fwd = forward_flops(a.model, a.hidden, cpp[0]["fc_width"], cpp[0]["window"])
    gflops = {}
    if fwd:
        for key, side in (("cpp", cpp), ("python", py)):
            gflops[key] = {"train": 3 * fwd * med(side, "train_samples_per_s") / 1e9,
                           "infer": fwd * med(side, "infer_samples_per_s") / 1e9}
        line = "work rate (%.3f GFLOP per sample forward, 3x in training): C++ train %.1f infer %.1f GFLOP/s, " \
               "Python train %.1f infer %.1f GFLOP/s" % (fwd / 1e9, gflops["cpp"]["train"], gflops["cpp"]["infer"],
                                                        gflops["python"]["train"], gflops["python"]["infer"])
        print(line)
        if sgemm:
            sq, gate = sgemm["square_2048"], sgemm["gru_gate_64x1024x1024"]
            print("sgemm here (median of the rounds), %d thread(s): %.1f GFLOP/s at 2048^2, %.1f at 64x1024x1024; "
                  "C++ training at %.0f%% / "
                  "%.0f%% of them, inference at %.0f%% / %.0f%% (target: training >= 85%% of the 1-core sgemm)" % (
                      a.threads, sq, gate, 100 * gflops["cpp"]["train"] / sq, 100 * gflops["cpp"]["train"] / gate,
                      100 * gflops["cpp"]["infer"] / sq, 100 * gflops["cpp"]["infer"] / gate))
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump({"cpp": cpp, "cpp_reference": ref, "python": py, "warnings": warnings, "loads": loads, "sgemm": sgemm, "sgemm_rounds": sgemms,
                       "gflops": gflops,
                       "summary": [dict(zip(("what", "cpp", "python", "ratio", "target"), r)) for r in rows]}, f,
                      indent=1)
        os.replace(a.json + ".tmp", a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
