#!/usr/bin/env python3
"""VQF 6D (Laidig and Seel, Information Fusion 2023; `pip install vqf numpy`) on BROAD logs, scored with
the same metric as the estimator crate's replay (BROAD paper: e = q_est * q_ref^-1 in the earth frame,
inclination = 2 acos(sqrt(e_w^2 + e_z^2)), RMS over the movement samples).

6D VQF has no heading reference, so only its inclination RMSE is comparable; its heading is printed
after removing the best constant heading offset, for information only.

Usage: python3 vqf_broad.py [--quat-dir DIR] [FILE ...]
  (default FILE: BROAD trial 14 under ../shared/data). With --quat-dir, VQF's orientation is also
  written per input row to DIR/<file>.vqf6d.csv (t_s,qw,qx,qy,qz: sensor to ENU, Hamilton, scalar
  first, as the reference), so `stairctl bench imu` can score it on exactly the samples it scores
  its own filter on.
Exit status: 0, or 2 when numpy or vqf cannot be imported (the reason on stderr).
Data: BROAD, D. Laidig, M. Caruso, A. Cereatti, T. Seel, Data 6(7):72, 2021, CC BY 4.0.
"""
import gzip
import os
import sys

try:
    import numpy as np
    from vqf import VQF
except ImportError as e:  # say why, in one line, and let the caller decide
    print(f"python `vqf` is not installed ({e}): pip install vqf numpy", file=sys.stderr)
    sys.exit(2)

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "../../../../shared/data/broad/14_undisturbed_slow_translation_with_breaks_B.csv.gz")


def load(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        names = f.readline().strip().split(",")
        data = np.loadtxt(f, delimiter=",")
    col = {n: i for i, n in enumerate(names)}
    pick = lambda *ns: data[:, [col[n] for n in ns]]
    return (data[:, col["t_s"]], pick("gyr_x", "gyr_y", "gyr_z"), pick("acc_x", "acc_y", "acc_z"),
            pick("opt_qw", "opt_qx", "opt_qy", "opt_qz"), data[:, col["movement"]] == 1)


def qmul(a, b):
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=1)


def conj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def errors(q_est, q_ref):
    e = qmul(q_est, conj(q_ref))
    w, z = e[:, 0], e[:, 3]
    incl = 2 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0, 1))
    head = 2 * np.arctan2(np.abs(z), np.abs(w))
    return incl, head


def run(path, quat_dir):
    t, gyr, acc, ref, movement = load(path)
    ts = float(np.median(np.diff(t)))
    out = VQF(ts).updateBatch(np.ascontiguousarray(gyr), np.ascontiguousarray(acc))
    q = out["quat6D"]
    if quat_dir is not None:
        name = os.path.join(quat_dir, os.path.basename(path) + ".vqf6d.csv")
        np.savetxt(name, np.column_stack([t, q]), delimiter=",", header="t_s,qw,qx,qy,qz",
                   comments="", fmt=["%.6f", "%.9f", "%.9f", "%.9f", "%.9f"])
    ok = movement & np.all(np.isfinite(ref), axis=1)
    ref = ref / np.linalg.norm(ref, axis=1, keepdims=True)
    incl, head = errors(q[ok], ref[ok])
    rms = lambda x: float(np.sqrt(np.mean(x * x)))
    # Heading after the best constant offset about up (6D has none of its own).
    e = qmul(q[ok], conj(ref[ok]))
    yaw = 2 * np.arctan2(e[:, 3], e[:, 0])
    offset = np.angle(np.mean(np.exp(1j * yaw)))
    rot = np.stack([np.full_like(yaw, np.cos(-offset / 2)), 0 * yaw, 0 * yaw, np.full_like(yaw, np.sin(-offset / 2))], 1)
    _, head_aligned = errors(qmul(rot, q[ok]), ref[ok])
    print(f"file: {os.path.basename(path)}  samples scored: {int(ok.sum())}  Ts = {ts:.6f} s")
    print(f"VQF 6D inclination RMSE: {np.degrees(rms(incl)):.3f} deg")
    print(f"VQF 6D heading RMSE after removing a constant offset (information only): {np.degrees(rms(head_aligned)):.3f} deg")


def main():
    args = sys.argv[1:]
    quat_dir = None
    if args[:1] == ["--quat-dir"]:
        if len(args) < 2:
            print("--quat-dir needs a directory", file=sys.stderr)
            sys.exit(1)
        quat_dir, args = args[1], args[2:]
    try:
        from importlib.metadata import version
        print(f"vqf {version('vqf')}, numpy {np.__version__}")
    except Exception:  # the version is information only
        pass
    for path in args or [DEFAULT]:
        run(path, quat_dir)


if __name__ == "__main__":
    main()
