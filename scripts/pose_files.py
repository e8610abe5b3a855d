"""Pose files of the benchmark scripts: one `NAME qw qx qy qz tx ty tz` line per image
(cam_from_world, COLMAP's order), `#` comments. Imported by the scripts' inline Python
(PYTHONPATH=scripts)."""
import numpy as np


def rotation(qw, qx, qy, qz):
    """The rotation matrix of a unit quaternion."""
    return np.array([[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
                     [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
                     [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]])


def rotation_and_centre(values):
    """(R, camera centre) of the seven numbers qw qx qy qz tx ty tz."""
    qw, qx, qy, qz, tx, ty, tz = values
    R = rotation(qw, qx, qy, qz)
    return R, -R.T @ np.array([tx, ty, tz])


def read_poses(path):
    """{name: (R, camera centre)} of a pose file."""
    poses = {}
    for line in open(path):
        p = line.split()
        if p and not p[0].startswith("#"):
            poses[p[0]] = rotation_and_centre(list(map(float, p[1:8])))
    return poses
