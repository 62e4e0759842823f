# One more visualiser, attached to a running graph (the graph's own, a second window, or a recorder of video).
#   sparsemocap launch visualiser.yaml [name:=viz2] [topics:="[pose, truth/pose]"] [video:=out.mp4] [trial:=02_02]
# Give each visualiser its own name: a second /visualiser would be listed twice by `sparsemocap node list`.
launch:
- arg: {name: name, default: "visualiser_2", description: "node name (unique in the graph)"}
- arg: {name: topics, default: "[pose]", description: "SkeletonPose topics, one avatar each"}
- arg: {name: trial, default: "02_02", description: "trial whose skeleton the poses use"}
- arg: {name: model, default: "", description: "or: a model artifact whose clips give the skeleton"}
- arg: {name: video, default: "", description: "MP4 output ('' = none)"}
- arg: {name: png, default: "", description: "PNG snapshot output ('' = none)"}
- node:
    pkg: sparsemocap
    exec: visualiser
    name: $(var name)
    param:
    - {name: topics, value: "$(var topics)"}
    - {name: trial, value: "$(var trial)"}
    - {name: model, value: "$(var model)"}
    - {name: video, value: "$(var video)"}
    - {name: png, value: "$(var png)"}
