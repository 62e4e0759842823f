"""Skeletons and motions: CMU ASF/AMC and BVH read, BVH write, forward kinematics.

>>> from sparsemocap.motion import load_motion
>>> m = load_motion("02_01")            # or a path to an .amc / .bvh
>>> positions, orientations = m.fk()    # (F, J, 3) metres world Y up, (F, J, 4) w x y z

``load_motion`` reads a file as it is; :func:`load_trial` is how the rest of the
package gets a trial: the same, minus a BVH conversion's frame-0 reference pose.

Quaternion maths live in :mod:`sparsemocap.motion.quat`; data location in
:mod:`sparsemocap.motion.data`.
"""

from .asf import read_amc, read_asf
from .bvh import read_bvh, write_bvh
from .canonical import CANONICAL_JOINTS, CANONICAL_NAMES, SITE_BONES, canonical_indices, canonical_positions, site_bone
from .data import data_root, find_trial, has_reference_pose, load_trial, trial_path
from .io import find_asf, load_motion
from .skeleton import Motion, MotionFormatError, Skeleton, fk_positions, forward_kinematics, reflect_quat

__all__ = [
    "Skeleton", "Motion", "MotionFormatError", "load_motion", "write_bvh", "read_bvh", "read_asf", "read_amc",
    "find_asf", "fk_positions", "forward_kinematics", "reflect_quat", "SITE_BONES", "CANONICAL_JOINTS", "CANONICAL_NAMES",
    "canonical_indices", "canonical_positions", "site_bone", "data_root", "find_trial", "trial_path", "load_trial",
    "has_reference_pose",
]
