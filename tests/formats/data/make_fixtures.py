#!/usr/bin/env python3
"""Generates the real-numpy fixtures the NPY and pickle tests read.

Run with Debian's python3-numpy (a development-time tool, never used by histpol itself):
    /usr/bin/python3 tests/formats/data/make_fixtures.py tests/formats/data
The tests hard-code the values below, so regenerate and commit both together.
"""
import os
import pickle
import sys

import numpy as np

out = sys.argv[1] if len(sys.argv) > 1 else "."
os.makedirs(out, exist_ok=True)
ref = np.arange(24, dtype=np.float64).reshape(2, 3, 4) * 0.5 - 3.0

# Plain arrays: every numeric dtype, both byte orders, C and Fortran order.
for descr in ["<f8", ">f8", "<f4", ">f4", "<f2", "<i8", ">i8", "<i4", ">i2", "|i1", "<u8", ">u4", "<u2", "|u1"]:
    a = (np.arange(24).reshape(2, 3, 4) * (1 if descr[1] in "iu" else 0.25)).astype(descr)
    np.save(os.path.join(out, f"plain_{descr[1:]}_{'be' if descr[0] == '>' else 'le'}.npy"), a)
np.save(os.path.join(out, "plain_bool.npy"), np.array([True, False, True]))
np.save(os.path.join(out, "fortran_f8.npy"), np.asfortranarray(ref))
np.save(os.path.join(out, "scalar_f8.npy"), np.float64(2.5))

# RISE calib dicts, exactly as the RISE calibration script saves them.
intr = {"750612070851": np.array([[922.37, 0, 637.55, 0], [0, 922.46, 368.38, 0], [0, 0, 1, 0]]),
        "043322070878": np.array([[909.73, 0, 645.75, 0], [0, 909.66, 349.66, 0], [0, 0, 1, 0]])}
np.save(os.path.join(out, "calib_intrinsics.npy"), intr, allow_pickle=True)
extr = {"750612070851": np.eye(4)[None] * 2.0, "043322070878": np.eye(4)[None]}
np.save(os.path.join(out, "calib_extrinsics.npy"), extr, allow_pickle=True)

# RH20T transformed dicts: lists of dicts with numpy scalars, int keys, nested containers.
tcp_base = {"036422060215": [{"timestamp": 1631270000000 + 100 * i,
                              "tcp": np.array([0.1 * i, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0]),
                              "robot_ft": np.zeros(6)} for i in range(3)]}
np.save(os.path.join(out, "rh20t_tcp_base.npy"), tcp_base, allow_pickle=True)
gripper = {"036422060215": {1631270000000 + 100 * i: {"gripper_command": [np.float64(10.0 * i), 50.0, 0],
                                                      "gripper_info": (np.int64(i), np.float32(0.5), True)}
                            for i in range(3)}}
np.save(os.path.join(out, "rh20t_gripper.npy"), gripper, allow_pickle=True)
np.save(os.path.join(out, "mixed.npy"), {"name": "cup", "none": None, "neg": -7, "big": 2 ** 40,
                                         "be": ref.astype(">f4"), "f": np.asfortranarray(ref),
                                         "tuple": (1, 2.5, "x"), "bytes": b"\x00\x01"}, allow_pickle=True)

# Other protocols numpy or users may produce.
for proto in (2, 4, 5):
    with open(os.path.join(out, f"proto{proto}.pkl"), "wb") as f:
        pickle.dump({"k": ref, "s": "text", "n": [1, 2, 3]}, f, protocol=proto)


class Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


with open(os.path.join(out, "evil.pkl"), "wb") as f:
    pickle.dump({"x": Evil()}, f, protocol=3)
