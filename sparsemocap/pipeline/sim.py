"""A CMU trial as the graph's sensor source and ground truth (the ``sim_imu`` and ``ground_truth`` nodes).

The signals are the dataset's signal path up to the calibrator's output
(:func:`sparsemocap.sensors.dataset.device_path`): ideal IMU signals of the
trial, one seeded virtual Wii Remote per site (~100 Hz with jitter, noise,
quantisation, bias; bias estimated at rest and removed). Device seeds are
derived from ``seed`` exactly as :func:`sparsemocap.sensors.dataset.synth_take`
does, so the graph sees the same devices as an offline take with that seed.
Trials are loaded with :func:`sparsemocap.motion.load_trial`, as for training and
evaluation: trial time 0 is the first captured frame (a BVH conversion's frame-0
reference pose is dropped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The one trial loader (a BVH conversion's frame-0 reference pose dropped, so the graph does not play it and
# then jump to the first captured frame), re-exported as ``sim.load_trial``.
from sparsemocap.motion.data import load_trial

__all__ = ["load_trial", "load_trial_parameter", "hold_after", "device_samples", "truth_frames", "SiteSamples", "merged_order"]


@dataclass
class SiteSamples:
    """One site's calibrated samples: times (n,) s from the trial's first frame, accel (n, 3) m/s², gyro (n, 3) rad/s."""

    times: np.ndarray
    accel: np.ndarray
    gyro: np.ndarray


def load_trial_parameter(node, trial: str, name: str = "trial"):
    """:func:`load_trial` for a node's parameter ``name``: a trial that is missing or unreadable stops the
    node's start-up with one line naming it (a configuration error, exit 78, which the launcher does not
    respawn) instead of a traceback."""
    from sparsemocap.graph.params import ParameterError

    try:
        return load_trial(trial)
    except (OSError, ValueError) as exc:  # DataNotFoundError, a malformed file or trial id
        raise ParameterError(f"node '{node.get_fully_qualified_name()}': parameter '{name}': {exc}") from None


def hold_after(motion, seconds: float | None, total_s: float | None = None):
    """The motion frozen at ``seconds`` (the subject stops; frames after repeat that pose).

    ``total_s`` extends (or cuts) the motion to that many seconds. None leaves it as is.
    """
    if seconds is None or seconds < 0:
        return motion
    fps = motion.fps
    k = min(int(round(seconds * fps)), motion.n_frames - 1)
    n = motion.n_frames if total_s is None else max(k + 1, int(round(total_s * fps)))
    idx = np.minimum(np.arange(n), k)
    return motion._with(root_translation=motion.root_translation[idx].copy(), rotations=motion.rotations[idx].copy())


def device_samples(motion, sites=None, seed: int = 0, noise: bool = True) -> dict[str, SiteSamples]:
    """Per site, what its calibrated virtual Wii Remote reports along ``motion``.

    Parameters
    ----------
    motion : Motion
    sites : sequence of SensorSite, default DEFAULT_SITES
    seed : int
        Device seeds are ``SeedSequence(seed).generate_state(W)``, as ``synth_take``.
    noise : bool
        False: the ideal signals at the mocap frames (no device model).
    """
    from sparsemocap.sensors.dataset import device_path
    from sparsemocap.sensors.sites import DEFAULT_SITES, synthesize
    from sparsemocap.sensors.wiimote import WiimoteModel, WiimoteParams

    sites = tuple(DEFAULT_SITES if sites is None else sites)
    ideal = synthesize(motion, sites)
    out = {}
    seeds = np.random.SeedSequence(seed).generate_state(len(sites))
    for w, s in enumerate(sites):
        if noise:
            t, a, g, _ = device_path(ideal, s.name, WiimoteModel(WiimoteParams(), seed=int(seeds[w])))
        else:
            t, a, g = ideal.times, ideal.accel[:, w], ideal.gyro[:, w]
        out[s.name] = SiteSamples(np.asarray(t, float), np.asarray(a, float), np.asarray(g, float))
    return out


def merged_order(samples: dict[str, SiteSamples], sites) -> list[tuple[float, str, int]]:
    """All samples of all sites as (time s, site, index), in time order (ties by site order)."""
    rows = [(float(t), w, s, i) for w, s in enumerate(sites) for i, t in enumerate(samples[s].times)]
    rows.sort()
    return [(t, s, i) for t, _, s, i in rows]


def truth_frames(motion, rate: float = 60.0):
    """Ground-truth pose at ``rate``: rotations (F, J, 4), root (F, 3) m, positions (F, J, 3) m, times (F,) s."""
    m = motion.resample(rate)
    pos, _ = m.fk()
    return m.rotations, m.root_translation, pos, np.arange(m.n_frames) / rate
