#!/usr/bin/env python3
"""PyTorch side of the autograd benchmark (docs/benchmarks.md, "Autograd training step").

Times one forward + backward + AdamW step of the same three models the C++ benchmark
(tests/benchmarks/autograd/bench_train_step.cpp) builds, with the same shapes and thread count.
Benchmark-only: histpol's product and tests never import torch.

Usage: bench_autograd_torch.py [--threads 2] [--steps 15] [--shapes a,b,c]
Prints one line per shape: "<shape> <median ms/step> <median process-CPU ms/step>".
"""
import argparse
import math
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


def transformer_model():
    # (a) 4-layer post-norm encoder, d 256, 8 heads, ff 1024, no dropout; 64 tokens, batch 32.
    layer = nn.TransformerEncoderLayer(256, 8, 1024, dropout=0.0, batch_first=True)
    model = nn.TransformerEncoder(layer, 4, enable_nested_tensor=False)
    x = torch.randn(32, 64, 256)
    target = torch.randn(32, 64, 256)
    return model, lambda: F.mse_loss(model(x), target)


class TrackEncoder(nn.Module):
    """(b) the paper's track encoder (Sec. 3.2): a patch MLP, temporal sinusoidal encodings, and
    one learnable token cross-attending over a track's patch embeddings."""

    def __init__(self, d=256, patch=4, heads=8, max_patches=75):
        super().__init__()
        self.patch = patch
        self.patch_encoder = nn.Sequential(nn.Linear(3 * patch, d), nn.ReLU(), nn.Linear(d, d))
        self.query = nn.Parameter(torch.randn(d) * 0.02)
        self.attn = nn.MultiheadAttention(d, heads, batch_first=True)
        pos = torch.arange(max_patches, dtype=torch.float64)[:, None]
        freq = torch.exp(-math.log(10000.0) * torch.arange(0, d, 2, dtype=torch.float64) / d)
        pe = torch.zeros(max_patches, d, dtype=torch.float64)
        pe[:, 0::2] = torch.sin(pos * freq)
        pe[:, 1::2] = torch.cos(pos * freq)
        self.register_buffer("pe", pe.float())

    def forward(self, tracks):  # tracks [B, N, T, 3] -> tokens [B, N, d]
        B, N, T, _ = tracks.shape
        n = T // self.patch
        x = self.patch_encoder(tracks.reshape(B * N, n, 3 * self.patch)) + self.pe[:n]
        q = self.query.expand(B * N, 1, -1)
        out, _ = self.attn(q, x, x, need_weights=False)
        return out.reshape(B, N, -1)


def track_encoder_model():
    model = TrackEncoder()
    tracks = torch.randn(32, 30, 300, 3)
    target = torch.randn(32, 30, 256)
    return model, lambda: F.mse_loss(model(tracks), target)


def cnn_model():
    # (c) 4 stride-2 3x3 convs (3-32-64-128-256) + ReLU, global average pool, linear 256 -> 64.
    chans = [3, 32, 64, 128, 256]
    layers = []
    for cin, cout in zip(chans[:-1], chans[1:]):
        layers += [nn.Conv2d(cin, cout, 3, stride=2, padding=1), nn.ReLU()]
    model = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Linear(256, 64))
    img = torch.randn(32, 3, 96, 96)
    target = torch.randn(32, 64)
    return model, lambda: F.mse_loss(model(img), target)


# "b-mha" and "c-nchw" are histpol's other implementations of (b) and (c) (plain attention, NCHW
# convolutions); PyTorch has one of each, so both names map to the same PyTorch model.
MODELS = {"a": transformer_model, "b": track_encoder_model, "b-mha": track_encoder_model,
          "c": cnn_model, "c-nchw": cnn_model}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--shapes", default="a,b,c")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    for name in args.shapes.split(","):
        model, loss_fn = MODELS[name]()
        opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
        times, cpu = [], []
        for i in range(args.warmup + args.steps):
            t0, c0 = time.perf_counter(), time.process_time()
            opt.zero_grad(set_to_none=False)
            loss = loss_fn()
            loss.backward()
            opt.step()
            if i >= args.warmup:
                times.append((time.perf_counter() - t0) * 1e3)
                cpu.append((time.process_time() - c0) * 1e3)
        times.sort()
        cpu.sort()
        print(f"{name} {times[len(times) // 2]:.2f} {cpu[len(cpu) // 2]:.2f}", flush=True)


if __name__ == "__main__":
    main()
