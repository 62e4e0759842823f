# Evaluation protocol (sparsemocap eval): the thesis's Table 5.2 on held-out data.
# Run: sparsemocap eval [config/eval.yaml] --out results/
# Every key is checked; see sparsemocap/eval/config.py for the schema and defaults.

seeds:
  train: 1          # virtual Wii Remote noise of the training takes
  test: 2           # ... of the test takes (never the training draw)
  validation: 3     # ... of the training trials re-synthesised for parameter selection
rate: 60.0          # model frame rate, Hz (the thesis's 60 Hz)
data_root: null     # null: the motion package's setting ($SPARSEMOCAP_DATA, config/data.yaml, ../shared/data)
sites: null         # null: the four default sites (wrists, ankles) of config/sensors.yaml; or a list of their names or of {name, bone, mounting, offset} mappings

# The free throw exists once: test on a re-performance of it.
reperformance:
  tempo: [0.85, 1.15]        # smoothly varying tempo, x
  period_s: [1.5, 4.0]       # periods of the tempo curve's three sinusoids, s
  mounting_jitter_deg: 5.0   # remotes strapped on again: random mounting rotation, 1 sigma per axis

# Parameters are chosen on the training trials only (never the test trials); docs/results.md says why so.
selection:
  # per-model: each model takes its own lowest mean validation error (the earlier scheme).
  # pooled: one candidate per method (each variant of ours, each baseline's value lists) for all single-motion
  #   models: the lowest mean over models of validation error / that model's mean-pose validation error on
  #   the same folds. A training set of one trial gives a noisy ranking per model; averaging over six models
  #   cancels much of that noise. The mixed model is always chosen on its own.
  scheme: pooled
  pool_reference: mean-pose   # mean-pose | best-baseline (lowest baseline validation error) | none (raw cm)
  # folds of a motion with one training trial (two or more trials of a motion: leave-one-trial-out):
  # blocks: `folds` contiguous time blocks (unseen phases of the motion); reperformance: the whole trial
  # validated on a re-performance of itself (time-warped, other noise, re-strapped: another performance of
  # seen phases, as every test is); blocks+reperformance: both. A trial too short for blocks (fewer than 20
  # clips per fold) gets the re-performance fold only.
  single_trial: blocks+reperformance
  folds: 3
  metric: rms_cm
  # mixed model: only candidates whose category accuracy on the validation folds reaches this share are
  # eligible (the stated requirement, >= 95 %), the lowest error among them wins. null: no gate.
  min_category_accuracy: 0.95
  # if none reaches it, the candidates within this share of the best validation accuracy are eligible:
  # smaller differences are validation noise (~1100 strongly correlated observations: a binomial standard
  # error of 1.3 points even if they were independent), so they cannot rank candidates; error does
  category_tolerance: 0.03

methods:
  ours:
    params: {length: 10, n_clusters: 10, threshold: 0.2, window: 3, n_paths: 3, p_threshold: 0.2}
    variants:                  # each is also reported as its own row `ours:<name>`
      # a list value inside a variant is a set of candidates, chosen on training data like the rest.
      # Fewer candidates (each is one more draw from validation noise): the emission width and graph
      # threshold are varied on `feature` only; each add-on varies only its own new parameter at the
      # middle width feature_scale 0.5.
      thesis: {}               # the thesis: hard cluster emissions (eq. 17), start in the first clip, G = 0.2
      # per-clip emission in the full weighted-PCA feature space; sigma = feature_scale x median NN distance
      feature: {emission: feature, start: uniform, threshold: [0.2, 0.5], feature_scale: [0.25, 0.5, 1.0]}
      # + the blended heading returning to the start heading with time constant heading_tau (s)
      feature-heading: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5, heading_tau: [0.25, 1.0]}
      # the observation also holds the h previous windows, scored against each clip's natural predecessors
      feature-history: {emission: feature, start: uniform, threshold: 0.5, feature_history: [1, 2],
                        feature_scale: 0.5, heading_tau: 1.0}
      # blend up to 10 paths, none dropped by p_threshold (KNN-like averaging over the lattice's paths)
      feature-blend: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5, heading_tau: 1.0,
                      n_paths: 10, p_threshold: 0.0}
      # the heading leaks toward the gyro-sensed heading (the ankle remotes' yaw rate, integrated) instead of
      # the start heading, time constant heading_tau (s): the gyro grid below (methods: "gyro heading grid")
      feature-gyro: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5,
                     heading_tau: [0.001, 0.1, 1.0, null], heading_source: gyro}
      # feature-gyro played tempo-adaptively: each kept path's clip is aligned to the observed window to a
      # fraction of a frame (training windows up to one hop before/after the clip, feature space) and the
      # frames since the previous observation are played along the training take at the rate that implies
      # (0.5-2x), instead of each clip's last hop frames at the exemplar's speed (playback: clip, the thesis).
      # (the tau -> infinity end is not offered: no leak lost to the gyro leak for every method on
      # single-motion validation)
      feature-aligned: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5,
                        heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, playback: aligned}
      # feature-aligned[tau 0.1] whose paths may also jump (sparsemocap/model/jump.py): each step is a graph edge
      # with probability (1 - eps) alpha_ij or a jump to any state with eps / n, so the lattice can reach the
      # nearest clip where no edge leads to it (diagnosed on the validation folds: the time blocks of unseen
      # phases, where the edge-bound lattice lost to nearest-window retrieval). A change of the HMM, not
      # post-processing: the baselines have no transitions to relax. eps -> 0 is feature-aligned.
      feature-jump: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5, heading_tau: 0.1,
                     heading_source: gyro, playback: aligned, transition_jump: [0.1, 0.5]}
      # ... with eq. 23's p_threshold 0.4: a second path is blended only when nearly as likely as the best
      # (on the re-performance folds the 0.2-blend of paths at other phases blurred the pose)
      feature-jump-sharp: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5, heading_tau: 0.1,
                           heading_source: gyro, playback: aligned, transition_jump: 0.5, p_threshold: 0.4}
      # ... with a confidence gate on eq. 23's blend (single_path_radius rho): the best path is played alone when
      # the observation is within rho median neighbour spacings (the unit of feature_scale) of its nearest state
      # template, else the v paths are blended as before. rho in {1.0, 1.5}: the two values of the diagnosis on
      # the validation folds only (re-performance folds ~0.5 spacings from a template, time blocks 2-3; one path
      # alone won the former and lost the latter); the protocol chooses among them and the rest on training data
      # transition_frames in {4, 8}: the junction's offset decays over 4 frames (the previous runs) or 8 (a
      # little more than one 5-frame hop). Set on the validation folds only (training data): the output's jitter
      # sits at the hop junctions, and of {4, 6, 8, 10} frames 6 and 8 lowered ours's validation error on five of
      # the six single-motion models and aligned KNN's on all six (10: ours on three); no test was decoded with
      # a value other than 4 before this grid. Decode-only (candidates share one fit); offered to every
      # baseline's latest family and to the mixed model's feature-filter-aligned too.
      feature-jump-gated: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5, heading_tau: 0.1,
                           heading_source: gyro, playback: aligned, transition_jump: 0.5, single_path_radius: [1.0, 1.5],
                           transition_frames: [4, 8]}
      # feature-jump-gated decided one observation late (decision_lag 1, fixed-lag smoothing): each observation's
      # clips are read one step back on the next observation's paths (sparsemocap/model/decode.py FixedLagDecision),
      # one hop (83 ms) more latency live. Offered after validation folds alone favoured it (bench/lag_validate.py,
      # bench/results/lag_validate.md); written before any test was decoded with it. Its parent's grid, so lag and
      # no lag meet on like terms; the selection below decides (docs/results.md, "Why this selection", item 8).
      feature-lag: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5, heading_tau: 0.1,
                    heading_source: gyro, playback: aligned, transition_jump: 0.5, single_path_radius: [1.0, 1.5],
                    transition_frames: [4, 8], decision_lag: 1}
      # feature-lag whose junction is a critically damped spring matching pose and angular velocity (junction_tau,
      # s; inertialization, sparsemocap/model/blend.py spring_offsets) instead of the linear 4- or 8-frame decay:
      # the junction's change of speed is what the jitter metric sees. tau in {0.035, 0.06} s (2.1 and 3.6 frames):
      # the two values measured on the validation folds alone (bench/jitter_validate.py, bench/results/
      # jitter_validate.md; docs/results.md "Why this selection", item 10). Decode-only; offered to every
      # baseline's aligned family and the polynomial's gyro family, and to the mixed model's feature-filter-lag.
      feature-spring: {emission: feature, start: uniform, threshold: 0.5, feature_scale: 0.5, heading_tau: 0.1,
                       heading_source: gyro, playback: aligned, transition_jump: 0.5, single_path_radius: [1.0, 1.5],
                       junction_tau: [0.035, 0.06], decision_lag: 1}
  # lists are candidates, chosen on training data like ours. heading_tau (s) is the same heading leak as
  # ours's blender offers (null = none, the thesis): post-processing any clip player can use, so it is
  # offered to every baseline too (docs/results.md: "Fairness"), with the same values as ours: toward the
  # start heading {null, 0.25, 1} s (ours: `feature`, `feature-heading`), toward the gyro-sensed heading
  # the gyro heading grid {0.001, 0.1, 1, null} s (ours: `feature-gyro`).
  # Gyro heading grid: time constants a decade apart from about one observation hop (0.1 s; hop 83 ms) to
  # 1 s, closed at both ends of the family by its limits: tau -> 0 (0.001 s, a = exp(-1/0.06 frames) ~ 6e-8:
  # the played heading is the start heading + the sensed heading; 0 itself is refused by the estimators)
  # and tau -> infinity (null: no leak, the clips' yaw integrated; where that candidate already exists,
  # as `heading_tau: null` of the start grid or ours's `feature` with the same parameters, it is not run
  # twice: sparsemocap/eval/protocol.py `_distinct`). 0.05 and
  # 0.25 s never won validation in a 5-value development run (within 0.1 % of their neighbours' pooled
  # scores) and 4 s lost pooled validation for every method in an earlier one: dropped for time.
  # A list of mappings is the union of grids.
  # transition_frames in {4, 8} (the junction between two observations' frames, see ours's feature-jump-gated):
  # offered in each baseline's aligned-playback family (KNN, PCA, LDA) and the polynomial's gyro family, the
  # families their validation chose in the previous run.
  # knn k in {1, 3}: k = 5 and 10 never won validation in this grid's development runs nor in the previous
  # run (pooled k=1 0.581, k=3 0.600, k=5 0.646, k=10 0.752); dropped for time
  # playback: aligned: tempo-adaptive playback as ours's `feature-aligned` (post-processing any
  # clip player can use, so it is offered to every clip-retrieving baseline; docs/results.md "Fairness"):
  # each retrieved clip (KNN: each of its k windows) is aligned to the observed window to a fraction of a
  # frame and played along its training take at the rate the nearest clip's alignment implies (0.5-2x),
  # with ours's feature-aligned heading grid. The polynomial predicts frames, not clips: nothing to re-time.
  # junction_tau in {0.035, 0.06} s (the spring junction, see ours's feature-spring) in the same families as the
  # junction length, in place of transition_frames (which the spring does not read)
  knn:
    - {k: [1, 3], heading_tau: [null, 0.25, 1.0]}
    - {k: [1, 3], heading_tau: [0.001, 0.1, 1.0, null], heading_source: gyro}
    - {k: [1, 3], heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, playback: aligned, transition_frames: [4, 8]}
    - {k: [1, 3], heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, playback: aligned, junction_tau: [0.035, 0.06]}
  pca:
    - {heading_tau: [null, 0.25, 1.0]}
    - {heading_tau: [0.001, 0.1, 1.0, null], heading_source: gyro}
    - {heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, playback: aligned, transition_frames: [4, 8]}
    - {heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, playback: aligned, junction_tau: [0.035, 0.06]}
  lda:
    - {heading_tau: [null, 0.25, 1.0]}
    - {heading_tau: [0.001, 0.1, 1.0, null], heading_source: gyro}
    - {heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, playback: aligned, transition_frames: [4, 8]}
    - {heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, playback: aligned, junction_tau: [0.035, 0.06]}
  # polynomial degree 1 only: degree 2 never won validation (pooled 0.717 vs 0.681; mixed 10.9 vs 9.1 cm)
  # in this grid's development runs nor in the previous run; dropped for time
  polynomial:
    - {degree: 1, ridge: 1.0, heading_tau: [null, 0.25, 1.0]}
    - {degree: 1, ridge: 1.0, heading_tau: [0.001, 0.1, 1.0, null], heading_source: gyro, transition_frames: [4, 8]}
    - {degree: 1, ridge: 1.0, heading_tau: [0.001, 0.1, 1.0, null], heading_source: gyro, junction_tau: [0.035, 0.06]}
  mean-pose: {}
  oracle: {}

motions:
  - {name: walking, train: ["02_01"], test: "02_02"}
  - {name: running, train: ["02_03"], test: "09_06"}
  - {name: sword playing, train: ["02_07", "02_08"], test: "02_09"}
  - {name: baseball pitch, train: ["124_01"], test: "124_02"}
  - {name: basketball free throw, train: ["124_04"], test: "124_04", same_trial: true}
  - name: "basketball: 06_14 -> 124_04"
    category: basketball free throw
    train: ["06_14"]
    test: "124_04"

# One model on all five thesis motions (G_threshold 0.35 for a mix, thesis §5).
mixed:
  name: mixed
  motions: [walking, running, sword playing, baseball pitch, basketball free throw]
  params: {threshold: 0.35}
  variants:                    # replace methods.ours.variants for this model
    thesis: {}
    category: {category_bonus: 2.0}                       # thesis §3.9: bonus for states of the sensed category
    feature-heading: {emission: feature, start: uniform, threshold: [0.35, 0.6], feature_scale: [0.25, 0.5], heading_tau: 1.0}
    # category_switch c: an edge between two categories' clips costs c (log units) in the lattice;
    # category_source features: the bonus goes to the category of a 1-NN vote of the last 6 windows' features
    feature-switch: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5, heading_tau: 1.0,
                     category_switch: [10.0, 30.0]}
    feature-switch-vote: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5, heading_tau: 1.0,
                          category_switch: [10.0, 30.0], category_source: features, category_neighbors: 1,
                          category_bonus: 2.0}
    feature-gyro: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5,
                   heading_tau: [0.001, 0.1, 1.0, null], heading_source: gyro}
    # category_source filter: a causal forward filter over the categories (leaves one with probability
    # hop / (fps x 2 s mean dwell) per observation; evidence: a kernel 2 neighbour spacings wide at each
    # category's nearest clip) gives its category the bonus 30 (a mask) while its posterior is >= 0.5, none else
    feature-filter: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5, heading_tau: [0.001, 0.1, 1.0],
                     heading_source: gyro, category_source: filter, category_dwell: 2.0, category_scale: 2.0,
                     category_confidence: 0.5, category_bonus: 30.0}
    # feature-filter with ours's tempo-adaptive playback (as the single-motion feature-aligned): added for
    # fairness, since the baselines are offered playback: aligned on every model (before the final run)
    feature-filter-aligned: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5,
                             heading_tau: [0.001, 0.1, 1.0], heading_source: gyro, category_source: filter,
                             category_dwell: 2.0, category_scale: 2.0, category_confidence: 0.5, category_bonus: 30.0,
                             playback: aligned, transition_frames: [4, 8]}
    # the single-motion choice's lattice (paths that may jump, gated blend) with the category filter
    # (FeatureJumpViterbi): docs/results.md, "Why this selection", item 7 (written before its run)
    feature-filter-jump: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5,
                          heading_tau: [0.1, 1.0], heading_source: gyro, category_source: filter,
                          category_dwell: 2.0, category_scale: 2.0, category_confidence: 0.5, category_bonus: 30.0,
                          playback: aligned, transition_frames: 8, transition_jump: 0.5, single_path_radius: 1.0}
    # feature-filter-aligned (junction 8, tau in {0.1, 1} s: its family's first and second at that junction in the
    # previous run) decided one observation late (decision_lag 1), as the single-motion feature-lag
    feature-filter-lag: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5, heading_tau: [0.1, 1.0],
                         heading_source: gyro, category_source: filter, category_dwell: 2.0, category_scale: 2.0,
                         category_confidence: 0.5, category_bonus: 30.0, playback: aligned, transition_frames: 8,
                         decision_lag: 1}
    # feature-filter-lag at tau 1 s (its family's choice in the previous run) with the spring junction of the
    # single-motion feature-spring, junction_tau in {0.035, 0.06} s
    feature-filter-spring: {emission: feature, start: uniform, threshold: 0.6, feature_scale: 0.5, heading_tau: 1.0,
                            heading_source: gyro, category_source: filter, category_dwell: 2.0, category_scale: 2.0,
                            category_confidence: 0.5, category_bonus: 30.0, playback: aligned,
                            junction_tau: [0.035, 0.06], decision_lag: 1}

# Mocap frames dropped at the start of a trial (after a BVH's frame-0 reference pose): the two BVH
# conversions jump in their first frames (over 20 g of ideal acceleration in frames 2-7).
trim_start: {"124_04": 10, "06_14": 10}
# The training poses every method retrieves and plays, low-passed (zero-phase Butterworth) at this cut-off, Hz,
# as the virtual sensors' trajectories are (docs/sensors.md): marker jitter out of the database; the truth scored
# against stays as captured. null: poses as captured (every run before this one). docs/results.md, "Why this
# selection", item 9 (bench/pose_cutoff_validate.py: RMS-neutral on the validation folds, jitter lower)
pose_cutoff_hz: 8.0

# The sensors carry no absolute heading: every reconstruction (and reference row) is turned about the
# vertical by the one angle per test take that best fits the ground truth ("sequence": least squares
# over the whole take; "start": over its first 10 frames; "none": raw eq. 25 in world axes).
# Heading drift within the take still counts in rms_cm; rms_heading_free_cm removes it per frame.
heading_alignment: sequence

plots: true
frames: null        # keep only the first N mocap frames of every trial (quick runs); null = all
