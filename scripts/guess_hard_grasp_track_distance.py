#!/usr/bin/env python3
"""How far the demonstrated lid grasp is from the tracked objects (docs/results.md, "add_salt and
guess_hard with object anchors"). For each stored guess_hard episode: the first frame after the
robot starts whose gripper command falls below half its maximum, the TCP there, and the
horizontal distance from it to the toy's and to the nearer lid's tracked centre (the mean of
their points at that frame). Standard library only (no numpy on the target machine).
Usage: python3 scripts/guess_hard_grasp_track_distance.py STORE [VARIANT]   (VARIANT: 3d)"""
import array, ast, glob, json, math, statistics, struct, sys


def read_npy(path):
    raw = open(path, 'rb').read()
    header_len = struct.unpack('<H', raw[8:10])[0]
    header = ast.literal_eval(raw[10:10 + header_len].decode())
    values = array.array({'<f8': 'd', '<f4': 'f'}[header['descr']])
    values.frombytes(raw[10 + header_len:])
    return values, header['shape']


def read_track_points(path):
    raw = open(path, 'rb').read()
    n = struct.unpack('<Q', raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    begin, end = header['points']['data_offsets']
    values = array.array('f')
    values.frombytes(raw[8 + n + begin:8 + n + end])
    return values, header['points']['shape'], header['__metadata__']


def main():
    store, variant = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else '3d')
    dist = {'TCP to the toy': [], 'TCP to the nearer lid': []}
    for episode in sorted(glob.glob(store + '/episodes/episode_*')):
        points, (_, K, T, _), meta = read_track_points(f'{episode}/tracks_{variant}.safetensors')
        objects, start = json.loads(meta['objects']), int(meta['robot_start_index'])
        tcp, tcp_shape = read_npy(episode + '/tcp_pose.npy')
        command, _ = read_npy(episode + '/gripper_command_m.npy')
        widest = max(command[start:])
        f = next(i for i in range(start, T) if command[i] < 0.5 * widest)
        row = tcp_shape[1]  # [T, 7]: xyz + quaternion
        tcp_xy = tcp[f * row:f * row + 2]
        centre = {o: [sum(points[((i * K + k) * T + f) * 3 + a] for k in range(K)) / K for a in range(2)]
                  for i, o in enumerate(objects)}
        horizontal_mm = lambda c: 1000 * math.hypot(c[0] - tcp_xy[0], c[1] - tcp_xy[1])
        dist['TCP to the toy'].append(horizontal_mm(centre['toy']))
        dist['TCP to the nearer lid'].append(min(horizontal_mm(centre[l]) for l in ('lid_0', 'lid_1')))
    for name, v in dist.items():
        v.sort()
        print(f'{name}: median {statistics.median(v):.1f} mm, 90th percentile {v[int(0.9 * len(v))]:.1f} mm, '
              f'over 30 mm in {sum(x > 30 for x in v)} of {len(v)} episodes')


if __name__ == '__main__':
    main()
