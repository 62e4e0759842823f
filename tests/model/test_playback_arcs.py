"""AlignedBlender's precomputed slerp arcs: fractional take frames as a direct slerp of the neighbouring frames gives them.

The expected values are computed independently, by ``quat.slerp`` of the two take
frames around each position (``TakeFrames.index``) and by linear interpolation of the
root; whole frames must be the stored frames exactly, and no arc may reach into the
next take.
"""

import numpy as np

from sparsemocap.model.blend import AlignedBlender, TakeFrames
from sparsemocap.motion import quat


def _two_takes(J=3, seed=0):
    """Clips (D = 4, hop 2) of two takes of 10 and 8 frames with random rotations and roots."""
    rng = np.random.default_rng(seed)
    frames = [quat.normalize(rng.normal(size=(10, J, 4))), quat.normalize(rng.normal(size=(8, J, 4)))]
    roots = [rng.normal(size=(10, 3)), rng.normal(size=(8, 3))]
    rot, root, take, start = [], [], [], []
    for t, (f, r) in enumerate(zip(frames, roots)):
        for s in range(0, len(f) - 4 + 1, 2):
            rot.append(f[s : s + 4]); root.append(r[s : s + 4]); take.append(t); start.append(s)
    rot, root, take, start = np.array(rot), np.array(root), np.array(take), np.array(start)
    b = AlignedBlender(rot, root, 2, take=take, start=start, take_rotations=TakeFrames(rot, take, start),
                       take_root=TakeFrames(root, take, start))
    return b, frames, roots, take, start


def test_fractional_frames_are_the_slerp_of_their_neighbours_within_their_take():
    b, frames, roots, take, start = _two_takes()
    states = np.array([2, 4, 6])  # take 0 at frame 4; take 1 at frames 0 and 4 (its last clip)
    pos = np.array([[-0.5, 0.25, 1.5, 3.0, 3.7, 9.0],    # clip frames; take frames 3.5 … 13 (clamped to 9)
                    [0.0, 0.5, 2.25, 6.5, 6.99, 7.0],
                    [-0.4, 0.0, 1.5, 2.5, 3.0, 5.0]])    # take 1 frames 3.6 … 9 (clamped to its last, 7)
    rot, root = b.frames_at(states, pos)
    assert rot.shape == (3, 6, 3, 4) and root.shape == (3, 6, 3)
    for p, s in enumerate(states):
        f, r = frames[take[s]], roots[take[s]]
        x = np.clip(start[s] + pos[p], 0, len(f) - 1)
        i0 = np.minimum(np.floor(x).astype(int), len(f) - 2)
        w = x - i0
        want = quat.slerp(f[i0], f[i0 + 1], np.broadcast_to(w[:, None], (6, 3)))
        np.testing.assert_allclose(rot[p], np.where((w == 0)[:, None, None], f[i0], want), atol=2e-15)
        np.testing.assert_allclose(root[p], (1 - w)[:, None] * r[i0] + w[:, None] * r[i0 + 1], atol=1e-15)
        whole = w == 0
        np.testing.assert_array_equal(rot[p][whole], f[i0[whole]])  # whole frames exactly, not re-normalised
    # a position clamped to a take's last frame is the end (weight 1) of the arc from the frame before: that
    # rotation (the sign of the shortest arc), never a frame of the next take
    np.testing.assert_allclose(np.abs((rot[0, 5] * frames[0][9]).sum(axis=-1)), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.abs((rot[2, 5] * frames[1][7]).sum(axis=-1)), 1.0, atol=1e-15)


def test_arcs_of_the_same_frame_pair_give_every_fraction():
    b, frames, _, _, _ = _two_takes(J=2, seed=1)
    t = np.linspace(0.0, 0.99, 12)
    rot, _ = b.frames_at(np.array([1]), (t + 1.0)[None])  # clip 1 starts at take 0 frame 2: frames 3 … 4
    want = quat.slerp(np.broadcast_to(frames[0][3], (12, 2, 4)), np.broadcast_to(frames[0][4], (12, 2, 4)),
                      np.broadcast_to(t[:, None], (12, 2)))
    np.testing.assert_allclose(rot[0], want, atol=2e-15)
