"""``synth_dataset`` and the ``sparsemocap dataset synth/info`` verbs on short real CMU trials."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from sparsemocap.cli import main
from sparsemocap.motion import load_motion
from sparsemocap.sensors.dataset import TrainingDataset, synth_dataset

WALK_FRAMES = (0, 240)  # 2 s of 02_01 at 120 fps


@pytest.fixture(scope="module")
def walk(shared_data):
    return synth_dataset(["02_01"], seed=5, data_root=shared_data, frames=WALK_FRAMES)


@pytest.fixture(scope="module")
def walk_ideal(shared_data):
    """No device, same filter: differences from ``walk`` are the device's alone."""
    return synth_dataset(["02_01"], seed=5, data_root=shared_data, frames=WALK_FRAMES, noise=False)


@pytest.fixture(scope="module")
def walk_raw(shared_data):
    """No device, no filter."""
    return synth_dataset(["02_01"], seed=5, data_root=shared_data, frames=WALK_FRAMES, noise=False, cutoff_hz=None)


def test_cli_synth_and_info(shared_data, tmp_path, capsys):
    out = tmp_path / "train.npz"
    rc = main(["dataset", "synth", "02_01", "--frames", "0:240", "-o", str(out), "--seed", "3", "--data", str(shared_data)])
    assert rc == 0
    err = capsys.readouterr().err
    assert "[1/1] 02_01" in err  # progress
    ds = TrainingDataset.load(out)
    assert len(ds) == 1
    take = ds[0]
    assert take.name == "02_01" and take.category == "walking"  # thesis category of 02_01
    assert take.fps == 60.0 and take.n_frames == 120  # 240 frames at 120 fps = 2 s
    assert take.sites == ("left_wrist", "right_wrist", "left_ankle", "right_ankle")
    assert take.accel.shape == (120, 4, 3) and take.rotations.shape == (120, 31, 4)
    p = take.provenance
    src = shared_data / "cmu" / "02" / "02_01.amc"
    assert p["method"] == "synth" and p["trial"] == "02_01"
    assert p["source"]["sha256"] == hashlib.sha256(src.read_bytes()).hexdigest()
    assert p["source"]["frames"] == [0, 240]
    assert len(p["devices"]) == 4 and "motionplus_block_hex" in p["devices"][0]["calibration"]
    assert [s["name"] for s in p["sites"]] == list(take.sites)
    assert main(["dataset", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "02_01" in text and "walking" in text and "120 frames" in text


def test_cli_errors_are_clear(shared_data, tmp_path, capsys):
    rc = main(["dataset", "synth", "99_98", "-o", str(tmp_path / "x.npz"), "--data", str(shared_data), "-q"])
    assert rc == 1
    assert "trial 99_98 not found" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    assert main(["dataset", "info", str(bad)]) == 1
    assert "bad.npz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["dataset", "synth", "02_01", "-o", "x.npz", "--frames", "9:3"])


def test_seeds_reproduce_and_differ(shared_data, walk):
    again = synth_dataset(["02_01"], seed=5, data_root=shared_data, frames=WALK_FRAMES)
    other = synth_dataset(["02_01"], seed=6, data_root=shared_data, frames=WALK_FRAMES)
    np.testing.assert_array_equal(walk[0].gyro, again[0].gyro)
    np.testing.assert_array_equal(walk[0].accel, again[0].accel)
    assert not np.array_equal(walk[0].gyro, other[0].gyro)
    np.testing.assert_array_equal(walk[0].rotations, other[0].rotations)  # the mocap is the same


def test_device_noise_has_the_expected_size(walk, walk_ideal):
    """Noisy vs ideal, from the Wii Remote model's documented figures, not from this code:
    gyro white noise ≈ 0.006 rad/s per sample, slow-range step 1/18.6 °/s, bias residual
    a few 1e-3 rad/s, scale spread 1 % of |ω| ≈ 2 rad/s → RMS difference < 0.05 rad/s; accel
    quantisation ≈ 0.1–0.2 m/s², gain spread ≈ 2 % of ~12 m/s², 1-count zero error ≈ 0.1 m/s²
    → RMS difference between 0.05 and 1 m/s². Both paths use the same 10 Hz filter."""
    n, i = walk[0], walk_ideal[0]
    d_gyro = np.sqrt(np.mean((n.gyro - i.gyro) ** 2))
    d_acc = np.sqrt(np.mean((n.accel - i.accel) ** 2))
    assert 0.0 < d_gyro < 0.05
    assert 0.05 < d_acc < 1.0
    # The ±3 g range of the ADXL330 clips ankle impacts.
    assert np.abs(n.accel).max() <= 3 * 9.80665 * 1.1


def test_sensor_data_lag_is_the_causal_filters_group_delay(walk, walk_raw):
    """Causal 2nd-order Butterworth at 10 Hz delays low frequencies by √2 / (2π·10 Hz) = 22.5 ms
    = 1.35 frames at 60 fps; cross-correlation against the unfiltered ideal gyro finds 1 or 2 frames."""
    n, i = walk[0].gyro, walk_raw[0].gyro
    a = (n - n.mean(0)).reshape(len(n), -1)
    b = (i - i.mean(0)).reshape(len(i), -1)
    lags = range(-4, 5)
    score = [np.sum(a[max(k, 0) : len(a) + min(k, 0)] * b[max(-k, 0) : len(b) + min(-k, 0)]) for k in lags]
    assert list(lags)[int(np.argmax(score))] in (1, 2)


def test_take_reloads_its_motion(walk, shared_data):
    motion = walk[0].load_motion()
    src = load_motion(shared_data / "cmu" / "02" / "02_01.amc").cut(*WALK_FRAMES).resample(60.0)
    pos, _ = motion.fk()
    ref, _ = src.fk()
    np.testing.assert_allclose(pos, ref, atol=1e-9)
    np.testing.assert_allclose(walk[0].positions(), ref, atol=1e-9)
    np.testing.assert_array_equal(walk[0].parents, src.skeleton.parents)


def test_bvh_trial(shared_data):
    # Frames 1-8 of this BVH (after the conversion's frame-0 reference pose, which is dropped) swing the
    # arms in from that pose (wrists at ~24 m/s): start after them.
    ds = synth_dataset(["124_04"], seed=1, data_root=shared_data, frames=(20, 140))
    take = ds[0]
    assert take.category == "basketball free throw" and take.skeleton["kind"] == "bvh"
    assert take.n_frames == 60 and take.provenance["source"]["path"].endswith("124_04.bvh")
    # Standing before the shot: every sensor reads about 1 g.
    assert np.linalg.norm(take.accel[:30], axis=-1).mean() == pytest.approx(9.81, rel=0.1)


def test_mirror_adds_reflected_takes(shared_data, walk):
    ds = synth_dataset(["02_01"], seed=5, data_root=shared_data, frames=WALK_FRAMES, mirror=True, noise=False)
    assert [t.name for t in ds] == ["02_01", "02_01~mirror"]
    plain, mirrored = ds
    # A reflection maps each sensor's readings by a fixed orthogonal transform: magnitudes are
    # preserved, with left and right swapped.
    lw, rw = plain.sites.index("left_wrist"), plain.sites.index("right_wrist")
    for field in ("accel", "gyro"):
        a, b = getattr(plain, field), getattr(mirrored, field)
        np.testing.assert_allclose(np.linalg.norm(b[:, lw], axis=-1), np.linalg.norm(a[:, rw], axis=-1), atol=1e-6)
    assert mirrored.provenance["mirrored"] and mirrored.skeleton["mirrored"]
    # Adding mirrors does not change the seeds of the plain takes.
    noisy = synth_dataset(["02_01"], seed=5, data_root=shared_data, frames=WALK_FRAMES, mirror=True)
    np.testing.assert_array_equal(noisy[0].gyro, walk[0].gyro)


def test_mocap_glitches_are_reported(shared_data, caplog):
    """124_04's first BVH frames swing the arms in from a reference pose at ~24 m/s: not a motion."""
    with caplog.at_level("WARNING", logger="sparsemocap.sensors.dataset"):
        ds = synth_dataset(["124_04"], seed=1, data_root=shared_data, frames=(0, 60))
    (warning,) = ds[0].provenance["warnings"]
    # Frames in the file's numbering: the take starts at file frame 1 (the reference pose, frame 0, is
    # dropped). File frame 2 is no longer above 20 g: its excess came from the jump out of the reference pose.
    assert ds[0].provenance["source"]["frames"] == [1, 61]
    assert "above 20 g" in warning and "source frame(s) 3-8" in warning
    # The advice works everywhere (reconstruct has no --frames; train's frames: keeps the first N):
    # cut the glitch off the start with motion convert, which has --start.
    assert "`sparsemocap motion convert 124_04 --start 9 -o cut.bvh`" in warning
    assert "--frames" not in warning
    assert "124_04" in caplog.text


def test_cli_simulate_collect(shared_data, tmp_path, capsys):
    out = tmp_path / "collected.npz"
    rc = main(["dataset", "simulate-collect", "02_01", "--frames", "0:240", "-o", str(out), "--seed", "2",
               "--data", str(shared_data)])
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    med = {line.split()[0]: float(line.split("median")[1].split()[0]) for line in lines}
    assert med["warp=activity"] < 1.0 < 10 * med["warp=activity"] < med["no"]
    take = TrainingDataset.load(out)[0]
    assert take.provenance["method"] == "collected" and take.category == "walking"
    assert take.n_frames == 120 and len(take.provenance["time_warp"]["segments"]) == 2
    assert take.provenance["user"]["kind"] == "simulated" and len(take.provenance["devices"]) == 4


def test_gyro_bias_comes_from_rest_calibration(walk):
    """The bias subtracted is the device's turn-on bias to within the rest window's error:
    σ ≈ 0.05 °/s/√Hz · √50 Hz = 0.35 °/s per sample, / √100 samples = 0.035 °/s, plus up to
    ~2 s of 0.02 °/s/√s drift ≈ 0.03 °/s; 0.2 °/s is over 4σ. The turn-on bias itself is ~1 °/s."""
    from sparsemocap.sensors.wiimote import WiimoteModel

    for dev in walk[0].provenance["devices"]:
        truth = WiimoteModel(seed=dev["device_seed"]).calibration.gyro_turn_on_bias_dps
        est = np.degrees(dev["gyro_bias_estimate_rad_s"])
        np.testing.assert_allclose(est, truth, atol=0.2)
