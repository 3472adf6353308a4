# The reference `mmae bench train --reference numpy` times the PCD update against: the same
# update as train/src/rbm.rs (`pcd_update`), at the same sizes, written with numpy, whose
# matrix products are those of the BLAS numpy was built with (OpenBLAS in the pip wheels).
#
# usage: python3 bench_train_reference.py REPEATS SPEC...
#   SPEC: name:visible:hidden:batch:chains:gibbs:kind   (kind: gaussian or binary)
# Prints one JSON object: {"numpy": VERSION, "blas": NAME, "pcd_update_ms": {name: median}}.
import json
import sys
import time

import numpy as np


def blas_name():
    try:
        config = np.show_config(mode="dicts")
        return config["Build Dependencies"]["blas"]["name"]
    except Exception:  # older numpy: no dict mode
        return "unknown"


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def pcd_update(rng, w, vb, hb, dw, dvb, dhb, q, chains, batch, gibbs, gaussian, lr):
    momentum, decay, target, cost = np.float32(0.5), np.float32(1e-4), np.float32(0.2), np.float32(0.1)
    b, c = np.float32(batch.shape[0]), np.float32(chains.shape[0])
    pos = sigmoid(batch @ w + hb)
    for _ in range(gibbs):
        h = sigmoid(chains @ w + hb)
        h = (rng.random(h.shape, dtype=np.float32) < h).astype(np.float32)
        chains = h @ w.T + vb
        if gaussian:
            chains += rng.standard_normal(chains.shape, dtype=np.float32)
        else:
            chains = sigmoid(chains)
            chains = (rng.random(chains.shape, dtype=np.float32) < chains).astype(np.float32)
    neg = sigmoid(chains @ w + hb)
    grad = batch.T @ pos / b - chains.T @ neg / c
    dw *= momentum
    dw += lr * (grad - decay * w)
    w += dw
    dvb[:] = momentum * dvb + lr * (batch.mean(axis=0) - chains.mean(axis=0))
    vb += dvb
    mean_pos = pos.mean(axis=0)
    q[:] = np.float32(0.9) * q + np.float32(0.1) * mean_pos
    dhb[:] = momentum * dhb + lr * (mean_pos - neg.mean(axis=0) + cost * (target - q))
    hb += dhb
    return chains


def time_spec(spec, repeats):
    name, visible, hidden, batch, n_chains, gibbs, kind = spec.split(":")
    visible, hidden, batch, n_chains, gibbs = map(int, (visible, hidden, batch, n_chains, gibbs))
    gaussian = kind == "gaussian"
    rng = np.random.default_rng(1)
    f32 = np.float32
    w = rng.uniform(-0.05, 0.05, (visible, hidden)).astype(f32)
    vb, hb = np.zeros(visible, f32), np.full(hidden, -2.0, f32)
    dw, dvb, dhb, q = np.zeros_like(w), np.zeros_like(vb), np.zeros_like(hb), np.full(hidden, 0.2, f32)
    if gaussian:
        data = rng.uniform(-2.0, 2.0, (batch, visible)).astype(f32)
    else:
        data = rng.random((batch, visible), dtype=f32)
    chains = data[:n_chains].copy() if n_chains <= batch else rng.random((n_chains, visible), dtype=f32)
    lr = f32(1e-3)
    times = []
    for i in range(repeats + 1):  # the first is a warm-up
        start = time.perf_counter()
        chains = pcd_update(rng, w, vb, hb, dw, dvb, dhb, q, chains, data, gibbs, gaussian, lr)
        if i > 0:
            times.append((time.perf_counter() - start) * 1e3)
    times.sort()
    return name, times[len(times) // 2]


def main():
    repeats = int(sys.argv[1])
    results = dict(time_spec(spec, repeats) for spec in sys.argv[2:])
    print(json.dumps({"numpy": np.__version__, "blas": blas_name(), "pcd_update_ms": results}))


if __name__ == "__main__":
    main()
