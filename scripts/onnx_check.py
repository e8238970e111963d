"""Runs an exported network in ONNX Runtime on stored inputs and compares with nav-cnn.

Usage: onnx_check.py CASES_DIR   (written by the `onnx` integration test: model.onnx,
cases.json and, per case, <name>.map.f32, <name>.state.f32, <name>.out.f32, little-endian;
each case names the graph output it checks, `q` of a Q-network or `command` of an actor).
Checks the model with the ONNX checker (full check, with shape inference), then each case:
max |out_ort - out_nav| <= 1e-5 * max(1, max |out_nav|), a relative 1e-5 on the scale of the
case's values (float32 sums in another order differ in the last bits). Prints one line per
case; exits 1 on a mismatch.
"""
import json
import pathlib
import sys

import numpy as np
import onnx
import onnxruntime as ort


def main() -> int:
    d = pathlib.Path(sys.argv[1])
    model = d / "model.onnx"
    onnx.checker.check_model(onnx.load(str(model)), full_check=True)
    sess = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()]
    cases = json.loads((d / "cases.json").read_text())
    worst = 0.0
    ok = True
    for c in cases:
        n = c["batch"]
        feeds = {"map": np.fromfile(d / f"{c['name']}.map.f32", dtype="<f4").reshape([n] + c["map"])}
        if "state" in names:
            feeds["state"] = np.fromfile(d / f"{c['name']}.state.f32", dtype="<f4").reshape(n, c["state"])
        out = c["output"]
        want = np.fromfile(d / f"{c['name']}.out.f32", dtype="<f4").reshape(n, c["len"])
        got = sess.run([out], feeds)[0]
        err = np.abs(got - want)
        bound = 1e-5 * max(1.0, float(np.abs(want).max()))
        worst = max(worst, float(err.max()))
        good = bool((err <= bound).all())
        ok &= good
        print(f"{c['name']}: {out}, batch {n}, max |d{out}| {err.max():.3g}, max |{out}| {np.abs(want).max():.3g}, {'ok' if good else 'MISMATCH'}")
    print(f"onnxruntime {ort.__version__}: {len(cases)} cases, worst difference {worst:.3g}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
