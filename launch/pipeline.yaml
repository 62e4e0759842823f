# The full live pipeline: real Wii Remotes -> calibrators -> feature_extractor -> hmm_decoder -> blender -> visualiser.
#   sparsemocap launch pipeline.yaml models:=DIR|m.smc      (remotes' ids in config/wiimote_driver.yaml)
launch:
- arg: {name: models, default: "$(env SPARSEMOCAP_MODELS models)", description: "folder of the model artifacts, or the methods file of sparsemocap train"}
- arg: {name: baselines, default: "false", description: "also run the four baseline decoders"}
- arg: {name: compose, default: "false", description: "the decoding chain in one process (true) or one process per node"}
- arg: {name: decision_lag, default: "-1", description: "observations hmm_decoder's decisions wait for: -1 the model's own (sparsemocap train's default: 1, one hop later and a little more accurate), 0 at once"}
- arg: {name: junction_tau, default: "-1", description: "how observations' frames join, for ours and the baselines: -1 each model's own, 0 a linear junction, > 0 a spring of that time constant, s (smoother)"}
- arg: {name: decode_prefix, default: "", description: "command the decoding process(es) run through, e.g. 'chrt -f 10'"}
- arg: {name: viz, default: "true", description: "start a visualiser"}
- arg: {name: video, default: "", description: "visualiser MP4 output ('' = none)"}
- include: {file: "$(dirname)/source_hardware.yaml"}
- include:
    file: "$(dirname)/decode.yaml"
    arg: [{name: models, value: "$(var models)"}, {name: baselines, value: "$(var baselines)"}, {name: compose, value: "$(var compose)"}, {name: decision_lag, value: "$(var decision_lag)"}, {name: junction_tau, value: "$(var junction_tau)"},
          {name: decode_prefix, value: "$(var decode_prefix)"}]
- node:
    {pkg: sparsemocap, exec: visualiser, name: visualiser, if: $(var viz),
     param: [{name: topics, value: "[pose]"}, {name: video, value: "$(var video)"}, {name: sync, value: latest}]}
