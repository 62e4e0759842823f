# Training config (sparsemocap train config/train.yaml -o model.smc).
# Every key is checked (an unknown key is an error naming it); defaults in sparsemocap/eval/config.py.

name: walking
trials: ["02_01"]          # trial ids or .amc/.bvh paths (relative to this file); the first trial's skeleton is the model's
dataset: null              # or a TrainingDataset .npz (sparsemocap dataset synth / collected) instead of trials
categories: {"02_01": walking}   # default: the thesis category of the trial, else "unknown"
seed: 1                    # noise seed of the virtual Wii Remotes (test with another one)
rate: 60.0                 # model frame rate, Hz
data_root: null            # null: $SPARSEMOCAP_DATA, config/data.yaml, ../shared/data
sites: null                # null: the four default sites (config/sensors.yaml); or a list of their names, e.g. [left_wrist, right_ankle], or of {name, bone, mounting, offset} mappings
frames: null               # only the first N mocap frames of each trial (quick runs)
pose_cutoff_hz: 8.0        # the training poses low-passed at this cut-off, Hz (marker jitter out; null: as captured), as the evaluation does
methods: [ours, knn, pca, lda, polynomial]

# sparsemocap.model.ReconstructionModel parameters: the variant the held-out evaluation chose on training data
# (`feature-lag[single_path_radius=1.0,transition_frames=8]`, docs/results.md). The thesis's own: emission:
# hard, start: first, transition_frames: 4, decision_lag: 0, and no heading_tau / heading_source / transition_jump /
# single_path_radius.
model:
  length: 10               # D, frames per clip
  n_clusters: 10           # M
  threshold: 0.5           # G_threshold (thesis: 0.2 for one motion, 0.35 for a mix)
  window: 3                # m, Viterbi window
  n_paths: 3               # v, paths kept for blending
  p_threshold: 0.2
  emission: feature        # hard (thesis eq. 17) | soft | clip | feature (weighted-PCA space; see docs/results.md)
  start: uniform           # first (thesis eq. 18) | uniform
  feature_scale: 0.5       # sigma of the feature emission, x the median nearest-neighbour distance of the clips
  heading_tau: 0.1         # s; the blended heading is pulled toward the gyro-sensed heading with this time constant
  heading_source: gyro     # start | gyro (heading change sensed at the ankles)
  playback: aligned        # clip (thesis: each clip at the exemplar's speed) | aligned (at the tempo the windows imply)
  transition_jump: 0.5     # a path step leaves the action graph with this probability (null: edges only, the thesis)
  single_path_radius: 1.0  # the best path plays alone within this many median template spacings (null: eq. 23 always)
  transition_frames: 8     # frames over which each junction's pose offset decays (thesis-style default 4)
  junction_tau: null       # s; a number makes each junction a spring matching pose and speed instead (smoother:
                           # 0.06 cuts baseball's jitter by 44 % for 0.7 % RMS, up to 4 % on other motions;
                           # offered, not chosen: docs/results.md)
  decision_lag: 1          # play each observation's clips one observation late, read off the next one's paths
                           # (one hop, 83 ms, more latency live; 0: at once, the thesis)

# the baselines' settings the same evaluation chose on training data (same heading and playback options)
baselines:
  knn: {k: 1, heading_tau: 0.1, heading_source: gyro, playback: aligned, transition_frames: 8}
  pca: {heading_tau: 0.1, heading_source: gyro, playback: aligned, transition_frames: 8}
  lda: {heading_tau: 0.1, heading_source: gyro, playback: aligned, transition_frames: 8}
  polynomial: {degree: 1, ridge: 1.0, heading_tau: 1.0, heading_source: gyro, transition_frames: 8}
