#!/usr/bin/python3
"""How far a revisit drives from the database drive, from two KITTI poses.txt files.

  /usr/bin/python3 training/drive_offsets.py DB/poses.txt QUERY/poses.txt

Prints, over the query poses, percentiles of the horizontal distance to the
nearest database pose and of the signed lateral offset (+ left of the
database pose's heading), and the fraction driven in the opposite direction.
Training revisits that sit exactly on the database poses teach a match that
real revisits (another lane, another day) do not offer.
"""
import sys

import numpy as np


def poses(path):
    return np.loadtxt(path).reshape(-1, 3, 4)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    db, q = poses(sys.argv[1]), poses(sys.argv[2])
    dist, lateral, opposite = [], [], 0
    for p in q:
        d = np.linalg.norm(db[:, :2, 3] - p[:2, 3], axis=1)
        j = int(d.argmin())
        dist.append(d[j])
        lateral.append((p[:2, 3] - db[j, :2, 3]) @ db[j, :2, 1])
        opposite += db[j, :2, 0] @ p[:2, 0] < 0
    pct = [10, 50, 90, 99]
    print(f"{len(q)} query poses, {len(db)} database poses")
    print("distance to the nearest database pose, percentiles " + ", ".join(
        f"{k}: {v:.2f} m" for k, v in zip(pct, np.percentile(dist, pct))))
    print("lateral offset, percentiles " + ", ".join(
        f"{k}: {v:+.2f} m" for k, v in zip([5, 50, 95], np.percentile(lateral, [5, 50, 95]))))
    print(f"opposite direction: {opposite / len(q):.3f} of the query poses")


if __name__ == "__main__":
    main()
