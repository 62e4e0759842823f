# The decoding half shared by every pipeline launch file (one definition):
# <site>/imu -> feature_extractor -> observation -> hmm_decoder -> paths -> blender -> pose,
# and optionally the four baseline decoders (window -> <method>/pose).
#   sparsemocap launch decode.yaml models:=DIR   (DIR holds ours.smc, knn.smc, pca.smc, lda.smc, polynomial.smc)
#   or, with the one file of `sparsemocap train`: models:=m.smc (each node takes its method from it)
#   [compose:=true]: the three decoding nodes in one process
launch:
- arg: {name: models, default: "$(env SPARSEMOCAP_MODELS models)", description: "folder of the model artifacts, or the methods file of sparsemocap train"}
- arg: {name: model, default: "$(var models)/ours.smc", description: "our model artifact (or a `sparsemocap train` methods file)"}
- arg: {name: knn_model, default: "$(var models)/knn.smc", description: "KNN artifact (or the methods file)"}
- arg: {name: pca_model, default: "$(var models)/pca.smc", description: "PCA artifact (or the methods file)"}
- arg: {name: lda_model, default: "$(var models)/lda.smc", description: "LDA artifact (or the methods file)"}
- arg: {name: polynomial_model, default: "$(var models)/polynomial.smc", description: "polynomial artifact (or the methods file)"}
- arg: {name: baselines, default: "false", description: "also run the KNN, PCA, LDA and polynomial decoders"}
- arg: {name: respawn, default: "true", description: "restart a decoding node that dies"}
- arg: {name: compose, default: "false", description: "feature_extractor, hmm_decoder and blender in one process (container 'decoding', intra-process delivery) instead of three"}
# compose:=false runs each node as its own process (the design's independent processes, the
# default); true loads all three into one container, which the supervisor respawns as a whole.
- arg: {name: decision_lag, default: "-1", description: "observations hmm_decoder's decisions wait for: -1 the model's own (sparsemocap train's default: 1, one hop later and a little more accurate), 0 at once"}
- arg: {name: junction_tau, default: "-1", description: "how observations' frames join, for ours and the baselines: -1 each model's own, 0 a linear junction, > 0 a spring of that time constant, s (smoother)"}
- arg: {name: decode_prefix, default: "", description: "command the decoding process(es) run through, e.g. 'chrt -f 10' (real-time priority, where permitted)"}
- container:
    name: decoding
    compose: $(var compose)
    launch-prefix: "$(var decode_prefix)"
    respawn: $(var respawn)
    respawn_delay: 0.5
    composable_node:
    - {pkg: sparsemocap, exec: feature_extractor, name: feature_extractor,
       param: [{from: "$(find-config feature_extractor.yaml)"}, {name: model, value: "$(var model)"}]}
    - {pkg: sparsemocap, exec: hmm_decoder, name: hmm_decoder,
       param: [{name: model, value: "$(var model)"}, {name: decision_lag, value: $(var decision_lag)}]}
    - {pkg: sparsemocap, exec: blender, name: blender,
       param: [{name: model, value: "$(var model)"}, {name: junction_tau, value: $(var junction_tau)}]}
- group:
  - node: {pkg: sparsemocap, exec: baseline_decoder, name: knn_decoder, respawn: $(var respawn), if: $(var baselines),
           param: [{name: method, value: knn}, {name: model, value: "$(var knn_model)"},
                   {name: junction_tau, value: $(var junction_tau)}]}
  - node: {pkg: sparsemocap, exec: baseline_decoder, name: pca_decoder, respawn: $(var respawn), if: $(var baselines),
           param: [{name: method, value: pca}, {name: model, value: "$(var pca_model)"},
                   {name: junction_tau, value: $(var junction_tau)}]}
  - node: {pkg: sparsemocap, exec: baseline_decoder, name: lda_decoder, respawn: $(var respawn), if: $(var baselines),
           param: [{name: method, value: lda}, {name: model, value: "$(var lda_model)"},
                   {name: junction_tau, value: $(var junction_tau)}]}
  - node: {pkg: sparsemocap, exec: baseline_decoder, name: polynomial_decoder, respawn: $(var respawn), if: $(var baselines),
           param: [{name: method, value: polynomial}, {name: model, value: "$(var polynomial_model)"},
                   {name: junction_tau, value: $(var junction_tau)}]}
