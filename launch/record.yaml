# Record a session: the sensor topics (and whatever the graph makes of them) to an MCAP file.
#   sparsemocap launch record.yaml out:=session.mcap [source:=hardware|virtual_wiimote|sim_imu|none]   (records every topic)
# Attach to an already running graph instead with: sparsemocap bag record -a -o session.mcap
launch:
- arg: {name: out, description: "output .mcap file"}
- arg: {name: source, default: hardware, description: "what to record", choice: [{value: hardware}, {value: virtual_wiimote}, {value: sim_imu}, {value: none}]}
- arg: {name: trial, default: "02_02", description: "virtual sources: CMU trial"}
- arg: {name: wait_for_topics, default: "[]", description: "sim_imu: start once these topics have subscribers"}
- include:
    file: "$(dirname)/source_$(var source).yaml"
    arg: [{name: trial, value: "$(var trial)"}, {name: wait_for_topics, value: "$(var wait_for_topics)"}]
- executable:
    name: recorder
    cmd: ["sparsemocap", "bag", "record", "-a", "-o", "$(var out)"]
    required: true  # a recorder that cannot write (or dies) stops the session: sensors running unrecorded are lost
