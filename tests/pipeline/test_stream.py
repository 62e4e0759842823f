"""Stream alignment, filtering and windowing against the offline path; the split decoder against reconstruct."""

from __future__ import annotations

import numpy as np
import pytest

from sparsemocap.model.clips import sensor_windows
from sparsemocap.pipeline import sim, stages, stream
from sparsemocap.sensors.dataset import condition

SITES = ("a", "b", "c")
T0 = 1_700_000_000_000_000_000


def _jittered(rng, n, rate=100.0, offset=0.0):
    t = offset + np.arange(n) / rate + rng.normal(0, 5e-4, n)
    return T0 + np.round(np.sort(t) * 1e9).astype(np.int64)


def _feed(aligner, samples):
    rows = sorted((int(st), w, s, i) for w, s in enumerate(SITES) for i, st in enumerate(samples[s][0]))
    out = []
    for st, _, s, i in rows:
        f = aligner.push(s, st, samples[s][1][i], samples[s][2][i])
        if f is not None:
            out.append(f)
    return out


def _samples(rng, n=300, offsets=(0.0, 0.003, 0.007)):
    return {s: (_jittered(rng, n, offset=o), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
            for s, o in zip(SITES, offsets)}


def test_aligner_matches_linear_interpolation_on_the_common_clock():
    rng = np.random.default_rng(0)
    samples = _samples(rng)
    frames = _feed(stream.SiteAligner(SITES, 60.0), samples)
    data = np.concatenate([f.data for f in frames])
    stamps = np.concatenate([f.stamp_ns for f in frames])
    origin = max(int(samples[s][0][0]) for s in SITES)       # every site has spoken
    assert stamps[0] == origin
    assert np.all(np.abs(np.diff(stamps) - 1e9 / 60) <= 1)
    # independent computation: interpolate each channel at the frame times
    t = np.arange(len(stamps)) / 60.0       # frame k at k/60 s after the origin
    for w, s in enumerate(SITES):
        ts = (samples[s][0] - origin) * 1e-9
        np.testing.assert_allclose(data[:, w, 0], np.interp(t, ts, samples[s][1][:, 0]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(data[:, w, 5], np.interp(t, ts, samples[s][2][:, 2]), rtol=0, atol=1e-12)
    # no frame is emitted before every site has a sample at or after it
    last = min(int(samples[s][0][-1]) for s in SITES)
    assert stamps[-1] <= last and last - stamps[-1] < 1e9 / 60


def test_streaming_equals_offline_bit_for_bit():
    rng = np.random.default_rng(1)
    samples = _samples(rng)
    al = stream.SiteAligner(SITES, 60.0)
    ws = stream.WindowStream(10, 5, 60.0, history=30)
    wins = [w for f in _feed(al, samples) for w in ws.push(f)]
    origin, frames = stream.frames_from_samples(samples, SITES, 60.0)
    assert origin == al.origin_ns
    offline = sensor_windows(frames, 10, 5)
    assert len(wins) == len(offline) > 10
    for w, o in zip(wins, offline):
        np.testing.assert_array_equal(w.data, o)
    # the category history is the last 30 frames' gyro up to the window's end
    i = 7
    end = 5 * i + 10
    np.testing.assert_array_equal(wins[i].gyro_history, frames[max(0, end - 30):end, :, 3:])


def test_filter_is_the_training_filter():
    rng = np.random.default_rng(2)
    samples = _samples(rng, offsets=(0.0, 0.0, 0.0))
    _, frames = stream.frames_from_samples(samples, SITES, 60.0)
    _, raw = stream.frames_from_samples(samples, SITES, 60.0, cutoff_hz=None)
    np.testing.assert_allclose(frames, condition(raw, 60.0), rtol=0, atol=0)


def test_a_late_site_is_reported_and_the_clock_does_not_shift():
    rng = np.random.default_rng(3)
    samples = _samples(rng, n=200)
    st, a, g = samples["b"]
    keep = (st - T0) < 0.8e9            # site b goes silent after 0.8 s
    samples["b"] = (st[keep], a[keep], g[keep])
    al = stream.SiteAligner(SITES, 60.0, late_s=0.25)
    frames = _feed(al, samples)
    stamps = np.concatenate([f.stamp_ns for f in frames])
    assert "b" in al.missing
    late = [f for f in frames if "b" in f.missing]
    assert late, "frames after the silence must say that b is missing"
    # the frame clock stays one clock: evenly spaced from the origin, no jump
    k = np.round((stamps - stamps[0]) * 60 / 1e9).astype(int)
    np.testing.assert_array_equal(k, np.arange(len(stamps)))
    # b is held at its last sample
    held = np.concatenate([f.data for f in late])[:, SITES.index("b"), 0]
    assert np.all(held == a[keep][-1, 0])
    # frames continue up to the other sites' data (within the lateness bound, never beyond it)
    assert stamps[-1] > st[keep][-1] + 0.25e9


def _frames_of(frames) -> tuple[np.ndarray, np.ndarray]:
    return np.concatenate([f.stamp_ns for f in frames]), np.concatenate([f.data for f in frames])


@pytest.mark.parametrize("bad", ["nan", "inf", "years ahead", "minutes ahead", "back in time"])
def test_one_bad_sample_is_refused_and_loses_nothing(bad):
    """A NaN, or one stamp off the timeline, changes no frame: the frames equal those without that sample."""
    rng = np.random.default_rng(5)
    samples = _samples(rng, n=200)
    clean = _frames_of(_feed(stream.SiteAligner(SITES, 60.0), samples))
    al = stream.SiteAligner(SITES, 60.0)
    rows = sorted((int(st), w, s, i) for w, s in enumerate(SITES) for i, st in enumerate(samples[s][0]))
    out = []
    for n, (st, _, s, i) in enumerate(rows):
        if n == 300:  # mid-stream, after every site has spoken: one extra, bad sample of site b
            value, stamp = np.ones(3), st
            if bad in ("nan", "inf"):
                value = np.array([1.0, float(bad), 0.0])
            else:
                stamp = st + {"years ahead": 3 * 365 * 86400 * 10**9, "minutes ahead": 600 * 10**9,
                              "back in time": -10**9}[bad]
            assert al.push("b", stamp, value, np.zeros(3)) is None
        f = al.push(s, st, samples[s][1][i], samples[s][2][i])
        if f is not None:
            out.append(f)
    stamps, data = _frames_of(out)
    np.testing.assert_array_equal(stamps, clean[0])
    np.testing.assert_array_equal(data, clean[1])
    reason = {"nan": "non-finite", "inf": "non-finite", "back in time": "not after the previous stamp"}.get(bad, "jump ahead")
    assert al.rejected["b"][reason] == 1 and al.dropped["b"] == 1 and al.resyncs == 0


def test_a_clock_that_moved_for_good_restarts_the_alignment():
    """Every site's stamps jump one hour ahead (a log replayed later): after resync_after samples of one
    site off the timeline, frames follow the new timeline, evenly spaced from its own origin."""
    rng = np.random.default_rng(6)
    first, second = _samples(rng, n=100), _samples(rng, n=100)
    hour = 3600 * 10**9
    second = {s: (st + hour + 10**9, a, g) for s, (st, a, g) in second.items()}
    al = stream.SiteAligner(SITES, 60.0, resync_after=10)
    before = _feed(al, first)
    after = _feed(al, second)
    assert al.resyncs == 1
    stamps = np.concatenate([f.stamp_ns for f in after])
    assert stamps[0] > T0 + hour and np.all(np.diff(stamps) > 0)
    # the new frames are on the new timeline's clock: 1/60 s apart, none filling the hour between
    assert len(stamps) > 45 and np.all(np.abs(np.diff(stamps) - 1e9 / 60) <= 1)  # ~0.1 s of 1 s lost to the resync
    assert len(np.concatenate([f.stamp_ns for f in before])) > 45


def _stamped(samples) -> dict:
    """Per site (stamps ns from T0, accel, gyro) of simulated device samples."""
    return {s: (T0 + np.round(v.times * 1e9).astype(np.int64), v.accel, v.gyro) for s, v in samples.items()}


def _observe_and_decode(model, samples, decoder):
    """The feature_extractor and hmm_decoder stages over samples in arrival order: (observation, decoded) per window."""
    sites = list(samples)
    rec = _stamped(samples)
    al = stream.SiteAligner(sites, 60.0)
    ws = stream.WindowStream(model.length, model.hop_, 60.0, history=model.category_frames)
    obs = stages.Observer(model)
    for _, s, i in sim.merged_order(samples, sites):
        f = al.push(s, rec[s][0][i], rec[s][1][i], rec[s][2][i])
        for w in ([] if f is None else ws.push(f)):
            o = obs.observe(w.data, w.gyro_history)
            for d in decoder.step(o.cluster, o.cluster_scores, o.features, o.limb_variation, context=o):
                yield d.context, d  # with decision_lag, an earlier observation's decision
    for d in decoder.flush():  # the end of the recording: what decision_lag still holds (as offline)
        yield d.context, d


# the feature emission with one window of history and the heading pulled toward the gyro-sensed
# heading: the observation carries the sensed heading changes through the decoder to the blender
FEATURE_GYRO = {"emission": "feature", "start": "uniform", "threshold": 0.5, "feature_history": 1,
                "heading_tau": 0.25, "heading_source": "gyro"}


# the mixed model's category filter (category_source="filter") needs two categories to decide between
FEATURE_FILTER = {"emission": "feature", "start": "uniform", "threshold": 0.6, "feature_scale": 0.5,
                  "heading_tau": 1.0, "heading_source": "gyro", "category_source": "filter", "category_bonus": 30.0}


# the paths may also jump off the action graph (transition_jump): the decoder node runs JumpViterbi
FEATURE_JUMP = {"emission": "feature", "start": "uniform", "threshold": 0.5, "feature_scale": 0.5,
                "heading_tau": 0.1, "heading_source": "gyro", "playback": "aligned", "transition_jump": 0.5}


@pytest.mark.parametrize("variant", ["thesis", "heading_tau", "feature-gyro", "feature-aligned", "feature-filter",
                                     "feature-jump", "feature-jump-gated", "feature-filter-jump", "feature-lag"])
def test_stages_chain_equals_model_reconstruct(models, shared_data, tmp_path, variant):
    """The three graph stages, one window at a time, give exactly the offline decoder's poses."""
    from sparsemocap.model import load_model
    from sparsemocap.pipeline.training import train_models

    if variant in ("feature-filter", "feature-filter-jump"):
        # the mixed model's filter, and the same with paths that may jump (FeatureJumpViterbi) and aligned playback
        params = FEATURE_FILTER if variant == "feature-filter" else \
            {**FEATURE_FILTER, "playback": "aligned", "transition_jump": 0.5, "single_path_radius": 1.0}
        paths = train_models(("02_01", "02_08"), seed=1, methods=(), model_params=params, cache=tmp_path,
                             data_root=shared_data, log=lambda msg: None)
        model = load_model(paths["ours"])
        assert len(stages.category_names(model)) == 2
        assert type(model.viterbi()).__name__ == ("FeatureViterbi" if variant == "feature-filter" else "FeatureJumpViterbi")
    elif variant in ("feature-jump", "feature-jump-gated", "feature-lag"):
        params = FEATURE_JUMP if variant == "feature-jump" else {**FEATURE_JUMP, "single_path_radius": 1.5}
        if variant == "feature-lag":  # each observation decided one observation late, from the next one's paths
            params = {**params, "decision_lag": 1}
        paths = train_models(("02_01",), seed=1, methods=(), model_params=params, cache=tmp_path,
                             data_root=shared_data, log=lambda msg: None)
        model = load_model(paths["ours"])
        assert type(model.viterbi()).__name__ == "JumpViterbi"
    elif variant in ("feature-gyro", "feature-aligned"):
        paths = train_models(("02_01",), seed=1, methods=(), model_params=FEATURE_GYRO, cache=tmp_path,
                             data_root=shared_data, log=lambda msg: None)
        model = load_model(paths["ours"])
        assert model.heading_tracker() is not None
        if variant == "feature-aligned":
            model.set_params(playback="aligned")  # tempo-adaptive: the decoder sends per-path end offsets
    else:
        model = load_model(models / "ours.smc")
    if variant == "heading_tau":
        model.set_params(heading_tau=1.0)  # the blender variant that holds the heading
    m = sim.load_trial("02_02")
    samples = sim.device_samples(m, seed=2)
    rec = _stamped(samples)
    _, frames = stream.frames_from_samples(rec, list(samples))
    rot_off, root_off = model.reconstruct(frames)
    dec, bl = stages.PathDecoder(model), stages.PoseBlender(model)
    R, P = [], []
    for o, d in _observe_and_decode(model, samples, dec):
        aligned = variant.startswith(("feature-aligned", "feature-jump")) or variant in ("feature-filter-jump",
                                                                                         "feature-lag")
        assert len(d.end_offsets) == (len(d.weights) if aligned else 0)
        r, root, pos = bl.step(d.path_states[:, -1], d.weights, d.stopped, sensed_dheading=o.sensed_dheading,
                               end_offsets=d.end_offsets)
        R.append(r)
        P.append(root)
    R, P = np.concatenate(R), np.concatenate(P)
    if variant in ("feature-jump-gated", "feature-lag"):  # the gate both played one path alone and blended
        assert 0 < dec.viterbi.single_path_steps_ < dec.viterbi.n_steps_, dec.viterbi.single_path_steps_
    assert len(R) >= len(rot_off) - model.hop_
    np.testing.assert_array_equal(R, rot_off[:len(R)])
    np.testing.assert_array_equal(P, root_off[:len(P)])


def test_a_filter_model_publishes_the_category_that_got_the_bonus(shared_data, tmp_path):
    """category_source="filter": the bonus of 30 masks the other category while the filter is decided, so the
    best path ends in the published category; eq. 24's variation share (what other models publish) does not
    follow it on sword playing (hands and legs both move)."""
    from sparsemocap.model import load_model
    from sparsemocap.pipeline.training import train_models

    paths = train_models(("02_01", "02_08"), seed=1, methods=(), model_params=FEATURE_FILTER, cache=tmp_path,
                         data_root=shared_data, log=lambda msg: None)
    model = load_model(paths["ours"])
    names = stages.category_names(model)
    dec = stages.PathDecoder(model)
    published, of_path = [], []
    for _, d in _observe_and_decode(model, sim.device_samples(sim.load_trial("02_09"), seed=2), dec):
        if dec.viterbi.category_filter.log_belief.max() >= np.log(model.category_confidence):  # decided
            published.append(d.category)
            of_path.append(names[model.state_category_[d.path_states[0, -1]]])
    assert len(published) > 50
    assert published == of_path


def test_skeleton_offsets_invert_forward_kinematics(models):
    from sparsemocap.model import load_model
    from sparsemocap.motion import forward_kinematics

    model = load_model(models / "ours.smc")
    parents, offsets = stages.model_skeleton(model)
    c = model.clips_
    pos = forward_kinematics(parents, offsets, c.root_translation[3], c.rotations[3])[0]
    np.testing.assert_allclose(pos, c.positions[3], atol=1e-9)


def test_stamp_guard_refuses_stray_stamps_and_follows_a_clock_that_moved():
    g = stream.StampGuard(max_jump_s=5.0, resync_after=3)
    s = 10**9
    assert g.check(10 * s, 9 * s, 9 * s) is None                     # 1 s on: the timeline
    assert g.check(14 * s, 9 * s) is None                            # exactly max_jump_s ahead is still on it
    assert g.check(15 * s + 1, 10 * s) == "jump ahead"
    assert g.check(9 * s, None, 10 * s) == "not after the previous stamp"
    assert g.check(11 * s, 10 * s, 10 * s) is None                   # a good stamp ends the run
    assert [g.check(t * s, 11 * s) for t in (100, 101, 102)] == ["jump ahead", "jump ahead", "resync"]
    assert g.check(103 * s, 102 * s) is None


def test_a_field_marked_not_measured_is_nan_never_zero():
    """sensor_msgs/Imu: covariance[0] = -1 means "not measured" (a remote without MotionPlus): its zeros are
    not a still wrist."""
    from sparsemocap.pipeline.messages import imu_arrays, imu_message

    msg = imu_message(1, "left_wrist", [0.0, 9.8, 0.0], [0.0, 0.0, 0.0])
    accel, gyro = imu_arrays(msg)
    assert np.isfinite(gyro).all() and np.allclose(accel, [0.0, 9.8, 0.0])
    msg.angular_velocity_covariance[0] = -1.0
    accel, gyro = imu_arrays(msg)
    assert np.isnan(gyro).all() and np.allclose(accel, [0.0, 9.8, 0.0])
    al = stream.SiteAligner(("left_wrist",), 60.0)
    assert al.push("left_wrist", 1, accel, gyro) is None and al.rejected["left_wrist"]["non-finite"] == 1
