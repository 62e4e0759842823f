"""The ``container:`` entity: composable nodes in one process (parsing, commands, errors)."""

from __future__ import annotations

import sys

import pytest
import yaml

from sparsemocap.graph.args import parse_ros_args
from sparsemocap.graph.container import parse_container_args
from sparsemocap.graph.launch import LaunchError, parse_launch_file, parse_launch_text
from sparsemocap.graph.params import load_params_file, params_for_node

EXE = {"talker": "x.demo:Talker", "listener": "x.demo:Listener", "relay": "x.demo:Relay",
       "script": [sys.executable, "/some/child.py"],
       "component_container": [sys.executable, "-m", "sparsemocap", "run", "component_container"]}

PAIR = """
launch:
- arg: {name: compose, default: "true"}
- arg: {name: rate, default: "5.0"}
- group:
  - push-ros-namespace: {namespace: robot}
  - container:
      name: pair
      compose: $(var compose)
      respawn: true
      respawn_delay: 0.5
      composable_node:
      - {pkg: sparsemocap, exec: talker, name: mouth, param: [{name: rate, value: $(var rate)}],
         remap: [{from: chatter, to: /shared/chatter}]}
      - {exec: listener, namespace: ears, remap: [{from: chatter, to: /shared/chatter}],
         param: [{name: count, value: 3}]}
      - {exec: relay, if: "false"}
"""


def parse(text, args=None):
    return parse_launch_text(text, args, executables=EXE)


def test_container_is_one_process_whose_nodes_keep_names_namespaces_params_and_remaps(tmp_path):
    (c,) = parse(PAIR).processes
    assert c.kind == "container" and c.label == "robot/pair" and c.respawn and c.respawn_delay == 0.5
    assert [n.fqn for n in c.nodes] == ["/robot/mouth", "/robot/ears/listener"]  # the `if: false` one is left out
    assert c.nodes[0].params == {"rate": 5.0} and c.nodes[0].remaps == [("chatter", "/shared/chatter")]
    # the command the container process parses back into one option set per node
    argv = c.command("/tmp/p.yaml")
    assert argv[:5] == EXE["component_container"]
    own, nodes = parse_container_args(argv[5:])
    assert own.node_name == "pair" and own.namespace == "/robot"
    assert [e for e, _ in nodes] == ["x.demo:Talker", "x.demo:Listener"]
    mouth, ears = nodes[0][1], nodes[1][1]
    assert (mouth.node_name, mouth.namespace, mouth.remaps) == ("mouth", "/robot", {"chatter": "/shared/chatter"})
    assert (ears.node_name, ears.namespace) == ("listener", "/robot/ears")
    assert mouth.params_files == ears.params_files == ["/tmp/p.yaml"]
    # one parameter file; each node finds its own entry in it, as it would in its own file
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(c.params_document()))
    doc = load_params_file(f)
    assert params_for_node([doc], "mouth", "/robot") == {"rate": 5.0}
    assert params_for_node([doc], "listener", "/robot/ears") == {"count": 3}


def test_compose_false_runs_the_same_nodes_as_separate_processes():
    procs = parse(PAIR, {"compose": "false", "rate": "7.5"}).processes
    assert [(p.kind, p.label) for p in procs] == [("node", "robot/mouth"), ("node", "robot/ears/listener")]
    assert all(p.respawn and p.respawn_delay == 0.5 for p in procs)  # the container's settings
    mouth = procs[0]
    assert mouth.params == {"rate": 7.5}
    opts = parse_ros_args(mouth.command("/tmp/p.yaml")[len(mouth.program):])
    assert (opts.node_name, opts.namespace, opts.remaps) == ("mouth", "/robot", {"chatter": "/shared/chatter"})
    assert mouth.program == [sys.executable, "-m", "sparsemocap", "run", "talker"]


def test_project_launch_files_switch_the_decoding_chain_with_compose():
    base = {"models": "/nonexistent", "viz": "false", "truth": "false"}
    sep = parse_launch_file("sim.yaml", base).processes
    comp = parse_launch_file("sim.yaml", dict(base, compose="true")).processes
    assert [p.label for p in sep] == ["sim_imu", "feature_extractor", "hmm_decoder", "blender"]
    assert [p.label for p in comp] == ["sim_imu", "decoding"]
    assert [n.fqn for n in comp[1].nodes] == ["/feature_extractor", "/hmm_decoder", "/blender"]
    assert [(n.params, n.remaps) for n in comp[1].nodes] == [(p.params, p.remaps) for p in sep[1:]]
    assert comp[1].respawn and all(p.respawn for p in sep[1:])
    for f in ("playback.yaml", "pipeline.yaml", "compare.yaml"):
        args = {"models": "/nonexistent", "compose": "true"} | ({"bag": "x.mcap"} if f == "playback.yaml" else {})
        kinds = [p.kind for p in parse_launch_file(f, args).processes]
        assert kinds.count("container") == 1, f


@pytest.mark.parametrize("text, pattern", [
    ("launch:\n- container: {name: c}\n",
     r"<string>:2:14: container 'c': missing required key 'composable_node'"),
    ("launch:\n- container: {composable_node: {exec: talker}}\n",
     r"<string>:2:32: container: 'composable_node' must be a list of node entries .* got a mapping"),
    ("launch:\n- container:\n    composable_node:\n    - {exec: talker, respawn: true}\n",
     r"<string>:4:22: composable_node 'talker': unknown key 'respawn' \(expected one of: pkg, exec, name"),
    ("launch:\n- container:\n    composable_node:\n    - {exec: talkr}\n",
     r"<string>:4:14: composable_node 'talkr': unknown executable 'talkr'"),
    ("launch:\n- container:\n    composable_node:\n    - {exec: script}\n",
     r"<string>:4:14: composable_node 'script': executable 'script' is a script .* cannot be loaded into a container"),
    ("launch:\n- container: {compose: maybe, composable_node: [{exec: talker}]}\n",
     r"<string>:2:24: container: 'compose' must be true or false \(or 1/0\); got 'maybe'"),
    ("launch:\n- container: {name: 9c, composable_node: [{exec: talker}]}\n",
     r"<string>:2:21: container '9c': bad container name '9c'"),
    ("launch:\n- container: {name: c, colour: red, composable_node: [{exec: talker}]}\n",
     r"<string>:2:24: container 'c': unknown key 'colour'"),
    ("launch:\n- node: {exec: talker}\n- container: {composable_node: [{exec: talker}]}\n",
     r"<string>:3:33: composable_node '/talker': a process named 'talker' is already launched at <string>:2:9"),
    ("launch:\n- node: {exec: component_container}\n",
     r"<string>:2:16: node 'component_container': a component container is written as a 'container:' entity"),
    ("launch:\n- container: {composable_node: [{exec: talker, remap: [{from: a}]}]}\n",
     r"composable_node '/talker': remap: missing required key 'to'"),
])
def test_bad_container_entries_name_place_key_expected_and_got(text, pattern):
    with pytest.raises(LaunchError, match=pattern):
        parse(text)


def test_container_errors_name_the_file_and_its_include_chain(tmp_path):
    (tmp_path / "inner.yaml").write_text("launch:\n- container:\n    composable_node:\n    - {exec: talker, nme: x}\n")
    (tmp_path / "outer.yaml").write_text("launch:\n- include: {file: inner.yaml}\n")
    with pytest.raises(LaunchError) as err:
        parse_launch_file(tmp_path / "outer.yaml", executables=EXE)
    text = str(err.value)
    assert "inner.yaml:4:22: composable_node 'talker': unknown key 'nme'" in text
    assert "included from" in text and "outer.yaml:2:12" in text


def test_launch_prefix_runs_the_container_or_each_separate_node_through_a_command():
    text = PAIR.replace("      respawn: true\n", "      respawn: true\n      launch-prefix: \"chrt -f 10\"\n")
    (c,) = parse(text).processes
    argv = c.command("/tmp/p.yaml")
    assert argv[:3] == ["chrt", "-f", "10"] and argv[3:8] == EXE["component_container"]
    assert argv.count("chrt") == 1  # the container's nodes run in it, not through the prefix again
    own, nodes = parse_container_args(argv[8:])
    assert [o.node_name for _, o in nodes] == ["mouth", "listener"]
    for p in parse(text, {"compose": "false"}).processes:
        assert p.command("/tmp/p.yaml")[:4] == ["chrt", "-f", "10", sys.executable]
    (x,) = parse("launch:\n- executable: {cmd: [echo, hi], launch-prefix: nice -n 5}\n").processes
    assert x.command() == ["nice", "-n", "5", "echo", "hi"]
    with pytest.raises(LaunchError, match="<string>:2:42: executable: cannot split launch-prefix 'nice \"5': No closing"):
        parse("launch:\n- executable: {cmd: echo, launch-prefix: 'nice \"5'}\n")
