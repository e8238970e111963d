#!/usr/bin/env python3
"""Run the reference CNN-DQN (shared/anchors.md) in PyTorch and ONNX Runtime and `nav bench cnn`
in the same run, and print the figures side by side.

Usage: python3 scripts/bench_torch.py [--rounds 3] [--quick] [--json]
Creates .venv-bench/ (torch CPU, onnx, onnxruntime from PyPI) on first use; needs the `nav`
binary built (`cargo build --release`).
"""
import argparse, json, os, subprocess, sys, time, venv, warnings

warnings.filterwarnings("ignore", category=DeprecationWarning)
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv-bench"


def ensure_venv():
    py = VENV / "bin" / "python"
    if not py.exists():
        venv.create(VENV, with_pip=True)
        subprocess.check_call([str(py), "-m", "pip", "install", "-q", "torch", "onnx", "onnxruntime"], cwd=ROOT)
    return py


def inner(args):
    import torch, torch.nn as nn
    torch.set_num_threads(args.threads)

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.b3 = nn.Conv2d(4, 8, 3, 2, 1)
            self.b5 = nn.Conv2d(4, 8, 5, 2, 2)
            self.c2 = nn.Conv2d(16, 32, 3, 2, 1)
            self.c3 = nn.Conv2d(32, 32, 3, 2, 1)
            self.f1 = nn.Linear(2048, 128)
            self.f2 = nn.Linear(128, 15)

        def forward(self, x):
            x = torch.relu(torch.cat([self.b3(x), self.b5(x)], 1))
            x = torch.relu(self.c2(x))
            x = torch.relu(self.c3(x))
            return self.f2(torch.relu(self.f1(x.flatten(1))))

    reps = 200 if args.quick else 2000
    net = Net().eval()
    x1 = torch.rand(1, 4, 64, 64)

    def med(f, n):
        for _ in range(10):
            f()
        t = []
        for _ in range(n):
            t0 = time.perf_counter(); f(); t.append(time.perf_counter() - t0)
        t.sort()
        return t[len(t) // 2]

    out = {}
    with torch.no_grad():
        out["torch_eager_b1_us"] = med(lambda: net(x1), reps) * 1e6
    try:
        import onnxruntime as ort
        path = ROOT / ".venv-bench" / "net.onnx"
        # The TorchScript exporter needs no onnxscript (the dynamo exporter of torch >= 2.9 does).
        torch.onnx.export(net, x1, str(path), input_names=["x"], dynamic_axes={"x": {0: "n"}}, dynamo=False)
        so = ort.SessionOptions(); so.intra_op_num_threads = args.threads; so.inter_op_num_threads = 1
        s = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        xn = x1.numpy()
        out["onnxruntime_b1_us"] = med(lambda: s.run(None, {"x": xn}), reps) * 1e6
        out["ort_version"] = ort.__version__
    except Exception as e:  # ORT missing or export failed: say so, do not invent a number
        out["onnxruntime_error"] = str(e)
    # DQN train step at batch 128: target forward, online forward, MSE at taken actions, Adam.
    tgt = Net(); onl = Net(); opt = torch.optim.Adam(onl.parameters(), lr=1e-4)
    xb, nb = torch.rand(128, 4, 64, 64), torch.rand(128, 4, 64, 64)
    a = torch.arange(128) % 15; r = torch.rand(128); d = (torch.arange(128) % 10 == 0).float()

    def step():
        with torch.no_grad():
            y = r + 0.99 * tgt(nb).max(1).values * (1 - d)
        q = onl(xb).gather(1, a[:, None]).squeeze(1)
        loss = ((q - y) ** 2).mean()
        opt.zero_grad(); loss.backward(); opt.step()

    out["torch_train_step_b128_ms"] = med(step, 5 if args.quick else 20) * 1e3
    out["torch_version"] = torch.__version__.split("+")[0]
    print(json.dumps(out))


def med(v):
    v = sorted(v)
    return v[len(v) // 2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1, help="threads of the PyTorch/ORT batch-1 runs")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds of each engine")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true", help="print the raw figures as JSON too")
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.inner:
        return inner(args)
    py = ensure_venv()
    nav = ROOT / "target" / "release" / "nav"
    flags = ["--quick"] if args.quick else []
    # The machine is shared and noisy: the engines run in alternating rounds and each figure
    # is the median over the rounds, so a burst of load hits both sides alike.
    ours, t1, t2 = [], [], []
    for _ in range(args.rounds):
        ours.append(json.loads(subprocess.check_output([str(nav), "bench", "cnn", "--json", *flags])))
        t1.append(json.loads(subprocess.check_output([str(py), __file__, "--inner", "--threads", "1", *flags])))
        t2.append(json.loads(subprocess.check_output([str(py), __file__, "--inner", "--threads", "2", *flags])))
    nb1 = med([o["forward_b1_us_median"] for o in ours])
    ns1 = med([o["train_step_b128_ms_median"] for o in ours])
    ns2 = med([o["train_step_b128_ms_median_2t"] for o in ours])
    pb1 = med([t["torch_eager_b1_us"] for t in t1])
    ps1 = med([t["torch_train_step_b128_ms"] for t in t1])
    ps2 = med([t["torch_train_step_b128_ms"] for t in t2])
    print(f"medians over {args.rounds} alternating rounds (kernels: {ours[0].get('isa', '?')})\n")
    print("| engine | batch-1 forward, 1 thread (µs) | train step b128, 1 thread (ms) | train step b128, 2 threads (ms) |")
    print("|---|---|---|---|")
    print(f"| nav-cnn | {nb1:.1f} | {ns1:.1f} | {ns2:.1f} |")
    print(f"| PyTorch {t1[0].get('torch_version', '')} eager | {pb1:.1f} | {ps1:.1f} | {ps2:.1f} |")
    ob1 = None
    if all("onnxruntime_b1_us" in t for t in t1):
        ob1 = med([t["onnxruntime_b1_us"] for t in t1])
        print(f"| ONNX Runtime {t1[0].get('ort_version', '')} | {ob1:.1f} | - | - |")
    else:
        print(f"| ONNX Runtime | unavailable: {t1[0].get('onnxruntime_error')} | - | - |")
    print()
    if ob1:
        per = [o["forward_b1_us_median"] / t["onnxruntime_b1_us"] for o, t in zip(ours, t1)]
        print(f"nav / ORT, batch-1 forward: {nb1 / ob1:.2f} (per round {', '.join(f'{r:.2f}' for r in per)}; target <= 0.6)")
    print(f"nav / PyTorch eager, batch-1 forward: {nb1 / pb1:.2f}")
    per = [o["train_step_b128_ms_median"] / t["torch_train_step_b128_ms"] for o, t in zip(ours, t1)]
    print(f"nav / PyTorch, train step, 1 thread: {ns1 / ps1:.2f} (per round {', '.join(f'{r:.2f}' for r in per)}; target <= 0.35)")
    per = [o["train_step_b128_ms_median_2t"] / t["torch_train_step_b128_ms"] for o, t in zip(ours, t2)]
    print(f"nav / PyTorch, train step, 2 threads: {ns2 / ps2:.2f} (per round {', '.join(f'{r:.2f}' for r in per)}; target <= 0.35)")
    if args.json:
        print(json.dumps({"nav": ours, "torch_1t": t1, "torch_2t": t2}))


if __name__ == "__main__":
    sys.exit(main())
