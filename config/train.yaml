# Training config (sparsemocap train config/train.yaml -o model.smc).
# Every key is checked (an unknown key is an error naming it); defaults in sparsemocap/eval/config.py.

name: walking
trials: ["02_01"]          # trial ids or .amc/.bvh paths; the first trial's skeleton is the model's
dataset: null              # or a TrainingDataset .npz (sparsemocap dataset synth / collected) instead of trials
categories: {"02_01": walking}   # default: the thesis category of the trial, else "unknown"
seed: 1                    # noise seed of the virtual Wii Remotes (test with another one)
rate: 60.0                 # model frame rate, Hz
data_root: null            # null: $SPARSEMOCAP_DATA, config/data.yaml, ../shared/data
sites: null                # null: the four default sites (config/sensors.yaml)
frames: null               # only the first N mocap frames of each trial (quick runs)
methods: [ours, knn, pca, lda, polynomial]

# sparsemocap.model.ReconstructionModel parameters (thesis §5 values). The held-out evaluation
# (docs/results.md) chose, on training data, emission: feature, start: uniform, feature_scale 0.25-1,
# mostly threshold: 0.5 instead. (The live graph's stages need `feature` handled like `clip` first.)
model:
  length: 10               # D, frames per clip
  n_clusters: 10           # M
  threshold: 0.2           # G_threshold (0.35 for a mix of motions)
  window: 3                # m, Viterbi window
  n_paths: 3               # v, paths kept for blending
  p_threshold: 0.2
  emission: hard           # hard (thesis eq. 17) | soft | clip | feature (weighted-PCA space; see docs/results.md)
  start: first             # first (thesis eq. 18) | uniform

baselines:
  knn: {k: 5}
  pca: {}
  lda: {}
  polynomial: {degree: 2, ridge: 1.0}
