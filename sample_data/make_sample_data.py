#!/usr/bin/env python3
"""Builds sample_data/rise: a small RISE-layout task folder made from one real Kinect frame.

Development-time tool (Debian's python3-numpy and python3-opencv), never used by histpol itself:
    /usr/bin/python3 sample_data/make_sample_data.py ../shared/data sample_data/rise

The calibration dicts are real numpy pickles written by np.save(..., allow_pickle=True), exactly
as RISE's calibration script saves them. Frames are 256x192 crops of the TUM RGB-D frame
(CC BY 4.0) scaled to 256x192 (x0.4), with the real depth converted to millimetres. The scene and
camera are static (one real frame); the TCP trajectory and gripper move.
"""
import json
import os
import shutil
import sys

import cv2
import numpy as np

shared, out = sys.argv[1], sys.argv[2]
color_full = cv2.imread(os.path.join(shared, "TUM_color.png"), cv2.IMREAD_COLOR)
depth_full = cv2.imread(os.path.join(shared, "TUM_depth.png"), cv2.IMREAD_UNCHANGED)  # 1/5000 m
depth_mm_full = (depth_full.astype(np.float64) / 5.0).round().astype(np.uint16)

GLOBAL, INHAND = "750612070851", "043322070878"
CALIB = "1700000000000"
W, H = 256, 192
shutil.rmtree(out, ignore_errors=True)

# Calibration. Intrinsics are stated for the camera's native 640x480, as RISE states them for
# 1280x720; ingest scales them by 0.4 to the 256x192 frames it finds.
calib_dir = os.path.join(out, "calib", CALIB)
os.makedirs(calib_dir)
K = np.array([[525.0, 0, 319.5, 0], [0, 525.0, 239.5, 0], [0, 0, 1, 0]])
np.save(os.path.join(calib_dir, "intrinsics.npy"), {GLOBAL: K, INHAND: K.copy()}, allow_pickle=True)
# The marker sits 1.2 m in front of the camera; the in-hand camera saw it from the calib pose.
T_cam_marker = np.array([[1, 0, 0, 0.0], [0, -1, 0, 0.1], [0, 0, -1, 1.2], [0, 0, 0, 1.0]])
calib_tcp = np.array([0.5, 0.0, 0.17, 0.0, 0.0, 1.0, 0.0])  # RISE's ready pose, xyz + wxyz
INHAND_CAM_TCP = np.array([[0, -1, 0, 0], [1, 0, 0, 0.077], [0, 0, 1, 0.2665], [0, 0, 0, 1.0]])


def pose_matrix(p):
    w, x, y, z = p[3:]
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p[:3]
    return T


# Marker frame := base frame here, so the in-hand extrinsic follows from the hand-eye constant.
T_base_icam = pose_matrix(calib_tcp) @ np.linalg.inv(INHAND_CAM_TCP)
extr = {GLOBAL: T_cam_marker[None], INHAND: np.linalg.inv(T_base_icam)[None]}
np.save(os.path.join(calib_dir, "extrinsics.npy"), extr, allow_pickle=True)
np.save(os.path.join(calib_dir, "tcp.npy"), calib_tcp)


def write_episode(name, t0, frames, finish_after, robot_start=None, task="sample_pick"):
    ep = os.path.join(out, "train", name)
    cam = os.path.join(ep, "cam_" + GLOBAL)
    for sub in ("color", "depth", "tcp", "gripper_command"):
        os.makedirs(os.path.join(cam, sub))
    with open(os.path.join(ep, "timestamp.txt"), "w") as f:
        f.write(CALIB + "\n")
    for i in range(frames):
        ts = t0 + 100 * i + (i % 3)  # 10 Hz with a little jitter, as a real recorder has
        color = cv2.resize(color_full, (W, H), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(depth_mm_full, (W, H), interpolation=cv2.INTER_NEAREST)
        cv2.imwrite(os.path.join(cam, "color", f"{ts}.png"), color)
        cv2.imwrite(os.path.join(cam, "depth", f"{ts}.png"), depth)
        s = i / max(1, frames - 1)
        tcp = np.array([0.45 + 0.1 * s, -0.05 + 0.1 * s, 0.25 - 0.12 * np.sin(np.pi * s), 0.0, 0.0, 1.0, 0.0])
        np.save(os.path.join(cam, "tcp", f"{ts}.npy"), tcp)
        permillage = 1000.0 if s < 0.5 else 300.0  # open, then close on the object
        np.save(os.path.join(cam, "gripper_command", f"{ts}.npy"), np.array([permillage, 30.0, 0.0]))
    meta = {"finish_time": t0 + 100 * finish_after + 50, "rating": 9, "task": task}
    if robot_start is not None:
        meta["robot_start_time"] = t0 + 100 * robot_start
    with open(os.path.join(ep, "metadata.json"), "w") as f:
        json.dump(meta, f, indent=2)


# Episode 1: 10 frames, the last one after finish_time (ingest drops it).
write_episode("scene_0001", 1700000100000, 10, finish_after=8)
# Episode 2: 10 frames, the first 3 recorded before the robot starts (pre-loaded memory).
write_episode("scene_0002", 1700000200000, 10, finish_after=9, robot_start=3)
