# Virtual sensors driven by a CMU trial -> the live graph -> visualiser.
#   sparsemocap launch sim.yaml trial:=02_02 models:=DIR|m.smc [source:=virtual_wiimote] [truth:=true] [video:=out.mp4] [compose:=true]
# source: sim_imu (calibrated samples straight from the trial, fast) or virtual_wiimote
# (sensors.yaml: virtual HID remotes -> driver -> calibrator). Only this include differs.
launch:
- arg: {name: trial, default: "02_02", description: "CMU trial driving the virtual sensors"}
- arg: {name: source, default: sim_imu, description: "sensor source", choice: [{value: sim_imu}, {value: virtual_wiimote}]}
- arg: {name: loop, default: "false", description: "repeat the trial (sim_imu; the ground truth follows)"}
- arg: {name: hold_after_s, default: "-1.0", description: "the subject stops at this trial time (<0: never)"}
- arg: {name: duration_s, default: "-1.0", description: "seconds to play (<0: the trial's length)"}
- arg: {name: wait_for_topics, default: "[observation, paths]", description: "the source starts once these topics have subscribers"}
- arg: {name: models, default: "$(env SPARSEMOCAP_MODELS models)", description: "folder of the model artifacts, or the methods file of sparsemocap train"}
- arg: {name: baselines, default: "false", description: "also run the four baseline decoders"}
- arg: {name: compose, default: "false", description: "the decoding chain in one process (true) or one process per node"}
- arg: {name: decision_lag, default: "-1", description: "observations hmm_decoder's decisions wait for: -1 the model's own (sparsemocap train's default: 1, one hop later and a little more accurate), 0 at once"}
- arg: {name: junction_tau, default: "-1", description: "how observations' frames join, for ours and the baselines: -1 each model's own, 0 a linear junction, > 0 a spring of that time constant, s (smoother)"}
- arg: {name: decode_prefix, default: "", description: "command the decoding process(es) run through, e.g. 'chrt -f 10'"}
- arg: {name: truth, default: "true", description: "publish the trial as truth/pose"}
- arg: {name: truth_offset_s, default: "0.0", description: "sources without sim/start: trial start after the first sample (virtual_wiimote: its rest_s, 3.0)"}
- arg: {name: viz, default: "true", description: "start a visualiser"}
- arg: {name: topics, default: "[truth/pose, pose]", description: "pose topics the visualiser shows (YAML list)"}
- arg: {name: video, default: "", description: "visualiser MP4 output ('' = none)"}
- arg: {name: png, default: "", description: "visualiser PNG snapshot ('' = none)"}
- arg: {name: png_at_s, default: "-1.0", description: "stream time of the PNG (<0: last frame)"}
- arg: {name: yaw, default: "0.0", description: "visualiser scene yaw, rad"}
- arg: {name: exit_idle_s, default: "0.0", description: "visualiser exits after this long without poses (0: never)"}
- include:
    file: "$(dirname)/source_$(var source).yaml"
    arg:
    - {name: trial, value: "$(var trial)"}
    - {name: wait_for_topics, value: "$(var wait_for_topics)"}
- include:
    file: "$(dirname)/decode.yaml"
    arg: [{name: models, value: "$(var models)"}, {name: baselines, value: "$(var baselines)"}, {name: compose, value: "$(var compose)"}, {name: decision_lag, value: "$(var decision_lag)"}, {name: junction_tau, value: "$(var junction_tau)"},
          {name: decode_prefix, value: "$(var decode_prefix)"}]
- node:
    pkg: sparsemocap
    exec: ground_truth
    name: ground_truth
    if: $(var truth)
    param:
    - {name: trial, value: "$(var trial)"}
    - {name: hold_after_s, value: $(var hold_after_s)}
    - {name: duration_s, value: $(var duration_s)}
    - {name: loop, value: $(var loop)}
    - {name: offset_s, value: $(var truth_offset_s)}
- node:
    pkg: sparsemocap
    exec: visualiser
    name: visualiser
    if: $(var viz)
    param:
    - {name: topics, value: $(var topics)}
    - {name: trial, value: "$(var trial)"}
    - {name: video, value: "$(var video)"}
    - {name: png, value: "$(var png)"}
    - {name: png_at_s, value: $(var png_at_s)}
    - {name: yaw, value: $(var yaw)}
    - {name: exit_idle_s, value: $(var exit_idle_s)}
