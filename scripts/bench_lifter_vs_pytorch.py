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
    import torch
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

    def step():
        opt.zero_grad()
        loss = mpjpe(net(x), target)
        loss.backward()
        opt.step()
        return loss.item()

    first = None
    for _ in range(a.warmup):
        l = step()
        first = l if first is None else first
    t0 = time.perf_counter()
    for _ in range(a.iters):
        last = step()
        first = last if first is None else first
    train_s = time.perf_counter() - t0

    net.eval()
    with torch.inference_mode():
        for _ in range(a.warmup):
            y = net(x)
        t0 = time.perf_counter()
        for _ in range(a.infer_iters):
            y = net(x)
        infer_s = time.perf_counter() - t0
    assert y.shape[0] == a.batch
    print(json.dumps({
        "train_samples_per_s": a.batch * a.iters / train_s,
        "infer_samples_per_s": a.batch * a.infer_iters / infer_s,
        "model": a.model, "hidden": a.hidden, "fc_width": fc, "window": t, "batch": a.batch,
        "threads": a.threads, "parameters": sum(p.numel() for p in net.parameters()),
        "train_seconds": train_s, "infer_seconds": infer_s, "first_loss": first, "last_loss": last,
        "torch": torch.__version__}))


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
    cpp, py, ref = [], [], []
    for r in range(a.rounds):
        cpp.append(run_json([exe, "bench", "lifter"] + common, env))
        if a.cpp_reference and a.model != "tcn":
            ref.append(run_json([exe, "bench", "lifter", "--reference"] + common, env))
        py.append(run_json([a.python, os.path.abspath(__file__), "--worker"] + common, env))
        print("round %d: C++ train %.1f infer %.1f | Python train %.1f infer %.1f samples/s" % (
            r + 1, cpp[-1]["train_samples_per_s"], cpp[-1]["infer_samples_per_s"],
            py[-1]["train_samples_per_s"], py[-1]["infer_samples_per_s"]), file=sys.stderr)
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
    print("| %-20s | %10s | %10s | %7s | %6s |" % ("", "C++", "Python", "ratio", "target"))
    print("|%s|%s|%s|%s|%s|" % ("-" * 22, "-" * 12, "-" * 12, "-" * 9, "-" * 8))
    for label, c, q, ratio, target in rows:
        print("| %-20s | %10.1f | %10.1f | %6.2fx | %6s |" % (label, c, q, ratio,
                                                            "%.1fx" % target if target else "-"))
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump({"cpp": cpp, "cpp_reference": ref, "python": py,
                       "summary": [dict(zip(("what", "cpp", "python", "ratio", "target"), r)) for r in rows]}, f,
                      indent=1)
        os.replace(a.json + ".tmp", a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
