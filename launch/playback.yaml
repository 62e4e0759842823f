# An MCAP recording in place of the sensors -> the same decoding graph -> visualiser.
#   sparsemocap launch playback.yaml bag:=run.mcap models:=DIR|m.smc [lockstep:=true] [rate:=1.0]
# The recording holds <site>/imu (calibrator output; record with record.yaml). To stand in for the
# driver instead, record the raw topics and add the calibrators (sensors.yaml's) here.
# The player plays the four <site>/imu topics only (topics:=...; a bag of `bag record -a` also holds the
# decoder's own outputs, which must not be played next to the live decoder), once the decoding nodes have
# subscribed (it waits up to 60 s).
launch:
- arg: {name: bag, description: "MCAP recording with the <site>/imu topics"}
- arg: {name: topics, default: "/left_wrist/imu,/right_wrist/imu,/left_ankle/imu,/right_ankle/imu",
         description: "recorded topics played (comma-separated; '' = every topic, e.g. a bag of raw topics for calibrators you add)"}
- arg: {name: rate, default: "1.0", description: "playback speed factor"}
- arg: {name: lockstep, default: "false", description: "each message processed by the graph before the next"}
- arg: {name: models, default: "$(env SPARSEMOCAP_MODELS models)", description: "folder of the model artifacts, or the methods file of sparsemocap train"}
- arg: {name: baselines, default: "false", description: "also run the four baseline decoders"}
- arg: {name: compose, default: "false", description: "the decoding chain in one process (true) or one process per node"}
- arg: {name: decision_lag, default: "-1", description: "observations hmm_decoder's decisions wait for: -1 the model's own (sparsemocap train's default: 1, one hop later and a little more accurate), 0 at once"}
- arg: {name: junction_tau, default: "-1", description: "how observations' frames join, for ours and the baselines: -1 each model's own, 0 a linear junction, > 0 a spring of that time constant, s (smoother)"}
- arg: {name: viz, default: "true", description: "start a visualiser"}
- arg: {name: player, default: "true", description: "start the player (false: play from another terminal once the graph is up)"}
- arg: {name: video, default: "", description: "visualiser MP4 output ('' = none)"}
- include:
    file: "$(dirname)/decode.yaml"
    arg: [{name: models, value: "$(var models)"}, {name: baselines, value: "$(var baselines)"}, {name: compose, value: "$(var compose)"}, {name: decision_lag, value: "$(var decision_lag)"}, {name: junction_tau, value: "$(var junction_tau)"}]
- group:
    if: $(var player)
    launch:
    - executable:
        name: player
        cmd: ["sparsemocap", "bag", "play", "$(var bag)", "--topics", "$(var topics)", "--rate", "$(var rate)", "--wait-for-subscribers", "60"]
        unless: $(var lockstep)
    - executable:
        name: player
        cmd: ["sparsemocap", "bag", "play", "$(var bag)", "--topics", "$(var topics)", "--lockstep", "--wait-for-subscribers", "60"]
        if: $(var lockstep)
- node:
    {pkg: sparsemocap, exec: visualiser, name: visualiser, if: $(var viz),
     param: [{name: topics, value: "[pose]"}, {name: video, value: "$(var video)"}]}
