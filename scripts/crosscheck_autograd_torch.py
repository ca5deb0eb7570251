#!/usr/bin/env python3
"""PyTorch half of the autograd cross-check (docs/autograd_torch_crosscheck.md).

Reads what tests/benchmarks/autograd/torch_crosscheck.cpp wrote for each case (the module's
weights under torch's state_dict names, the inputs, the output gradient R, histpol's output and
gradients), loads the same weights into the equivalent torch module with strict=True, runs the
same inputs, back-propagates the same R, and prints the largest differences. Benchmark-style:
torch is never a dependency of histpol or of its tests.

    crosscheck_autograd_torch.py DIR [--tol 1e-9]

Exits 1 if any difference exceeds --tol times the largest magnitude of the compared tensor.
"""
import argparse
import json
import struct
import sys
from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F

DTYPES = {"F64": torch.float64, "F32": torch.float32, "I64": torch.int64, "U8": torch.uint8}


def read_safetensors(path):
    """A minimal reader: the 8-byte header length, the JSON header, the byte buffer."""
    raw = Path(path).read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    data = raw[8 + n:]
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        b, e = info["data_offsets"]
        t = torch.frombuffer(bytearray(data[b:e]), dtype=DTYPES[info["dtype"]])
        out[name] = t.reshape(info["shape"]).clone()
    return out


def causal(n):
    return torch.triu(torch.ones(n, n, dtype=torch.bool), diagonal=1)  # True = hidden


class AttentionPool(nn.Module):
    def __init__(self, d, h):
        super().__init__()
        self.query = nn.Parameter(torch.zeros(d))
        self.attn = nn.MultiheadAttention(d, h, batch_first=True)

    def forward(self, x, pad):
        q = self.query.view(1, 1, -1).expand(x.shape[0], 1, -1)
        return self.attn(q, x, x, key_padding_mask=pad, need_weights=False)[0].squeeze(1)


class FiLM(nn.Module):
    def __init__(self, cond, c):
        super().__init__()
        self.c = c
        self.linear = nn.Linear(cond, 2 * c)

    def forward(self, x, cond):
        gb = self.linear(cond)
        shape = (x.shape[0], self.c) + (1,) * (x.dim() - 2)
        return x * gb[:, :self.c].reshape(shape) + gb[:, self.c:].reshape(shape)


class ResNetBlock(nn.Module):
    """torchvision's BasicBlock with GroupNorm, as histpol's nn::ResNetBlock."""

    def __init__(self, cin, cout, stride, groups):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.norm1 = nn.GroupNorm(groups, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.norm2 = nn.GroupNorm(groups, cout)
        self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, 0, bias=False),
                                        nn.GroupNorm(groups, cout))

    def forward(self, x):
        h = F.relu(self.norm1(self.conv1(x)))
        return F.relu(self.norm2(self.conv2(h)) + self.downsample(x))


def enc_layer(**kw):
    return nn.TransformerEncoderLayer(8, 2, 16, dropout=0.0, batch_first=True, **kw)


def dec_layer(**kw):
    return nn.TransformerDecoderLayer(8, 2, 16, dropout=0.0, batch_first=True, **kw)


# name -> (module factory or None, forward(module, inputs, aux))
CASES = {
    "linear": (lambda: nn.Linear(5, 3), lambda m, i, a: m(i["x"])),
    "mlp_gelu": (lambda: nn.Sequential(nn.Linear(5, 7), nn.GELU(), nn.Linear(7, 7), nn.GELU(),
                                       nn.Linear(7, 2)), lambda m, i, a: m(i["x"])),
    "layer_norm": (lambda: nn.LayerNorm(6), lambda m, i, a: m(i["x"])),
    "group_norm": (lambda: nn.GroupNorm(2, 6), lambda m, i, a: m(i["x"])),
    "mha_self_causal": (lambda: nn.MultiheadAttention(8, 2, batch_first=True),
                        lambda m, i, a: m(i["x"], i["x"], i["x"], attn_mask=causal(5),
                                          need_weights=False)[0]),
    "mha_cross_padded": (lambda: nn.MultiheadAttention(8, 2, batch_first=True),
                         lambda m, i, a: m(i["q"], i["mem"], i["mem"],
                                           key_padding_mask=a["pad"].bool(),
                                           need_weights=False)[0]),
    "mha_separate_kv": (lambda: nn.MultiheadAttention(8, 4, batch_first=True),
                        lambda m, i, a: m(i["q"], i["k"], i["v"], need_weights=False)[0]),
    "encoder_post_relu_padded": (
        lambda: nn.TransformerEncoder(enc_layer(), 2, enable_nested_tensor=False),
        lambda m, i, a: m(i["x"], src_key_padding_mask=a["pad"].bool())),
    "encoder_pre_gelu_causal_norm": (
        lambda: nn.TransformerEncoder(enc_layer(activation="gelu", norm_first=True), 2,
                                      norm=nn.LayerNorm(8), enable_nested_tensor=False),
        lambda m, i, a: m(i["x"], mask=causal(5))),
    "decoder_layer_post": (lambda: dec_layer(),
                           lambda m, i, a: m(i["tgt"], i["mem"], tgt_mask=causal(4),
                                             memory_key_padding_mask=a["mem_pad"].bool())),
    "decoder_pre_norm": (lambda: nn.TransformerDecoder(dec_layer(norm_first=True), 2,
                                                       norm=nn.LayerNorm(8)),
                         lambda m, i, a: m(i["tgt"], i["mem"], tgt_mask=causal(4))),
    "conv2d_s2_p1": (lambda: nn.Conv2d(3, 4, 3, 2, 1), lambda m, i, a: m(i["x"])),
    "conv1d_s2_p1": (lambda: nn.Conv1d(3, 5, 3, 2, 1), lambda m, i, a: m(i["x"])),
    "resnet_block_downsample": (lambda: ResNetBlock(4, 8, 2, 2), lambda m, i, a: m(i["x"])),
    "attention_pool_padded": (lambda: AttentionPool(8, 2),
                              lambda m, i, a: m(i["x"], a["pad"].bool())),
    "film": (lambda: FiLM(4, 3), lambda m, i, a: m(i["x"], i["cond"])),
    "embedding": (lambda: nn.Embedding(6, 4), lambda m, i, a: m(a["idx"])),
    "encoder_d256_bench_layer": (
        lambda: nn.TransformerEncoder(nn.TransformerEncoderLayer(256, 8, 1024, dropout=0.0,
                                                                 batch_first=True), 1,
                                      enable_nested_tensor=False),
        lambda m, i, a: m(i["x"])),
    "conv2d_32_64_bench_layer": (lambda: nn.Conv2d(32, 64, 3, 2, 1), lambda m, i, a: m(i["x"])),
    "activations": (None, lambda m, i, a: torch.stack([
        F.gelu(i["x"]), F.gelu(i["x"], approximate="tanh"), F.silu(i["x"]), F.mish(i["x"]),
        torch.sigmoid(i["x"]), torch.tanh(i["x"]), F.relu(i["x"]), F.softmax(i["x"], -1),
        F.log_softmax(i["x"], 0)])),
    "losses": (None, lambda m, i, a: torch.stack([
        F.mse_loss(i["pred"], i["target"]), F.l1_loss(i["pred"], i["target"]),
        F.smooth_l1_loss(i["pred"], i["target"], beta=0.5),
        F.cross_entropy(i["logits"], a["labels"], ignore_index=-100)])),
    "pooling": (None, lambda m, i, a: torch.cat([
        F.max_pool2d(i["x"], 3, 2, 1).flatten(1), F.avg_pool2d(i["x"], 2, 2, 0).flatten(1)], 1)),
}


def rel_err(got, want):
    scale = max(want.abs().max().item(), 1e-30)
    return (got - want).abs().max().item() / scale


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--tol", type=float, default=1e-9)
    args = ap.parse_args()
    d = Path(args.dir)
    torch.manual_seed(0)
    worst, failed = 0.0, []
    print(f"torch {torch.__version__}; errors are max |histpol - torch| / max |torch| per tensor")
    print("| case | dtype | output | input grads | parameter grads (count) | worst tensor |")
    print("|---|---|---|---|---|---|")
    for name, (factory, fwd) in CASES.items():
        io = read_safetensors(d / f"{name}.io.safetensors")
        dtype = io["out"].dtype
        inputs = {k[3:]: v.clone().requires_grad_(f"grad.in.{k[3:]}" in io)
                  for k, v in io.items() if k.startswith("in.")}
        aux = {k[4:]: v for k, v in io.items() if k.startswith("aux.")}
        module = None
        if factory is not None:
            module = factory().to(dtype)
            module.load_state_dict(read_safetensors(d / f"{name}.weights.safetensors"),
                                   strict=True)
            module.train()  # dropout is 0 everywhere; train mode avoids torch's inference fast paths
        out = fwd(module, inputs, aux)
        out.backward(io["seed"])
        errs = {"out": rel_err(out.detach(), io["out"])}
        gin = [rel_err(v.grad, io[f"grad.in.{k}"]) for k, v in inputs.items() if v.requires_grad]
        for k, v in inputs.items():
            if v.requires_grad:
                errs[f"grad.in.{k}"] = rel_err(v.grad, io[f"grad.in.{k}"])
        gpar = []
        if module is not None:
            for pname, p in module.named_parameters():
                e = rel_err(p.grad, io[f"grad.param.{pname}"])
                errs[f"grad.param.{pname}"] = e
                gpar.append(e)
        key = max(errs, key=errs.get)
        worst = max(worst, errs[key])
        if errs[key] > args.tol:
            failed.append(name)
        fmt = lambda v: f"{max(v):.1e}" if v else "-"
        print(f"| {name} | {str(dtype).split('.')[-1]} | {errs['out']:.1e} | {fmt(gin)} | "
              f"{fmt(gpar)} ({len(gpar)}) | {key} |")
    print(f"\nworst relative error {worst:.2e} over {len(CASES)} cases; tolerance {args.tol:g}: "
          + ("all within" if not failed else "EXCEEDED by " + ", ".join(failed)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
