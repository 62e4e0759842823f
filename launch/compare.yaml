# Ground truth + ours + the four baselines side by side (thesis Fig. 4.2), driven by a CMU trial.
#   sparsemocap launch compare.yaml trial:=02_02 models:=DIR|m.smc [video:=compare.mp4 png:=compare.png]
launch:
- arg: {name: trial, default: "02_02", description: "held-out CMU trial driving the virtual sensors"}
- arg: {name: source, default: sim_imu, description: "sensor source", choice: [{value: sim_imu}, {value: virtual_wiimote}]}
- arg: {name: models, default: "$(env SPARSEMOCAP_MODELS models)", description: "folder with ours.smc and the baselines' .smc, or the methods file of sparsemocap train"}
- arg: {name: video, default: "", description: "MP4 output ('' = none)"}
- arg: {name: png, default: "", description: "PNG snapshot ('' = none)"}
- arg: {name: png_at_s, default: "-1.0", description: "stream time of the PNG (<0: last frame)"}
- arg: {name: yaw, default: "0.0", description: "scene yaw, rad"}
- arg: {name: exit_idle_s, default: "0.0", description: "the visualiser exits after this long without poses (0: never)"}
- arg: {name: compose, default: "false", description: "the decoding chain in one process (true) or one process per node"}
- arg: {name: junction_tau, default: "-1", description: "how observations' frames join, for ours and the baselines alike: -1 each model's own, 0 a linear junction, > 0 a spring of that time constant, s (smoother)"}
- include:
    file: "$(dirname)/sim.yaml"
    arg:
    - {name: trial, value: "$(var trial)"}
    - {name: source, value: "$(var source)"}
    - {name: models, value: "$(var models)"}
    - {name: baselines, value: "true"}
    - {name: truth, value: "true"}
    - {name: topics, value: "[truth/pose, pose, knn/pose, pca/pose, lda/pose, polynomial/pose]"}
    - {name: wait_for_topics, value: "[observation, paths, window, truth/pose, pose, knn/pose, pca/pose, lda/pose, polynomial/pose]"}
    - {name: video, value: "$(var video)"}
    - {name: png, value: "$(var png)"}
    - {name: png_at_s, value: "$(var png_at_s)"}
    - {name: yaw, value: "$(var yaw)"}
    - {name: exit_idle_s, value: "$(var exit_idle_s)"}
    - {name: compose, value: "$(var compose)"}
    - {name: junction_tau, value: "$(var junction_tau)"}
