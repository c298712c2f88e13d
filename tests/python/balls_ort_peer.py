"""Runs models/ball.onnx through Python onnxruntime on a raw float32 tensor written by
crates/skytrack-balls/tests/ort_python.rs, so the Rust `ort` output can be compared with it:
balls_ort_peer.py MODEL INPUT.f32 HEIGHT WIDTH OUTPUT.f32 [REPEAT] (little-endian float32, NCHW).
With REPEAT, the session runs the input that many more times and prints the fastest run's
time (`min_ms=`): the reference of crates/skytrack-balls/tests/speed_against_onnxruntime.rs."""

import sys
import time

import numpy as np
import onnxruntime as ort


def main():
    model, inp, height, width, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    x = np.fromfile(inp, dtype="<f4")
    if x.size != 3 * height * width:
        raise SystemExit(f"{inp}: {x.size} floats, expected 3 * {height} * {width}")
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    sess = ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])
    (name,) = [i.name for i in sess.get_inputs()]
    y = sess.run(None, {name: x.reshape(1, 3, height, width)})[0]
    print(f"onnxruntime {ort.__version__}: output {list(y.shape)}")
    if len(sys.argv) > 6:
        feed = {name: x.reshape(1, 3, height, width)}
        times = []
        for _ in range(int(sys.argv[6])):
            t0 = time.perf_counter()
            sess.run(None, feed)
            times.append((time.perf_counter() - t0) * 1e3)
        print(f"runs={len(times)} min_ms={min(times):.3f} median_ms={float(np.median(times)):.3f}")
    y.astype("<f4").tofile(out)


if __name__ == "__main__":
    main()
