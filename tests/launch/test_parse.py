"""The launch-file parser on inline YAML: arguments, substitutions, includes, groups, params, errors."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from sparsemocap.graph.launch import (
    LaunchError,
    parse_cli_arguments,
    parse_launch_file,
    parse_launch_text,
)
from sparsemocap.resources import resource_dir

EXE = {"talker": "x:Talker", "listener": "x:Listener", "calibrator": "x:Calibrator"}


def parse(text, args=None, filename=None):
    return parse_launch_text(text, args, executables=EXE, filename=filename)


def one(text, args=None, filename=None):
    (proc,) = parse(text, args, filename).processes
    return proc


# ------------------------------------------------------------------ arguments


ARGS = """
launch:
- arg: {name: trial, default: "02_02", choice: [{value: "02_02"}, {value: "02_03"}]}
- arg: {name: rate}
- node: {exec: talker, name: "t_$(var trial)", param: [{name: rate, value: $(var rate)}]}
"""


def test_arg_default_and_command_line_value():
    proc = one(ARGS, {"rate": "50"})
    assert proc.node_name == "t_02_02"
    assert proc.params == {"rate": 50}  # unquoted substitution result typed like YAML
    assert one(ARGS, {"rate": "2.5", "trial": "02_03"}).node_name == "t_02_03"


def test_missing_required_arg_is_refused_by_name():
    with pytest.raises(LaunchError, match=r"<string>:4:8: launch argument 'rate' is required .*rate:=VALUE"):
        parse(ARGS)


def test_value_outside_choice_is_refused_by_name():
    with pytest.raises(LaunchError, match=r"launch argument 'trial' must be one of \['02_02', '02_03'\]; got '99'"):
        parse(ARGS, {"rate": "1", "trial": "99"})


def test_unknown_command_line_arg_lists_declared_ones():
    with pytest.raises(LaunchError, match=r"unknown launch argument\(s\) ratee .*declared: rate, trial"):
        parse(ARGS, {"rate": "1", "ratee": "2"})


def test_cli_argument_syntax():
    assert parse_cli_arguments(["a:=1", "b:=x:=y", "c:="]) == {"a": "1", "b": "x:=y", "c": ""}
    with pytest.raises(LaunchError, match="name:=value"):
        parse_cli_arguments(["a=1"])


def test_let_defines_a_variable():
    text = """
launch:
- arg: {name: a, default: left}
- let: {name: b, value: "$(var a)_wrist"}
- node: {exec: talker, namespace: "$(var b)"}
"""
    assert one(text).fqn == "/left_wrist/talker"


# ------------------------------------------------------------------ substitutions


def test_env_substitution_with_and_without_default(monkeypatch):
    monkeypatch.setenv("SPM_TEST_NS", "envns")
    monkeypatch.delenv("SPM_TEST_MISSING", raising=False)
    text = """
launch:
- node: {exec: talker, namespace: "$(env SPM_TEST_NS)", name: "$(env SPM_TEST_MISSING fallback)"}
"""
    assert one(text).fqn == "/envns/fallback"
    with pytest.raises(LaunchError, match=r"<string>:3:35: \$\(env SPM_TEST_MISSING\): environment variable"):
        parse("""
launch:
- node: {exec: talker, namespace: "$(env SPM_TEST_MISSING)"}
""")


def test_dirname_find_launch_and_nesting(tmp_path):
    text = """
launch:
- arg: {name: f, default: talker_listener}
- executable: {cmd: ["cat", "$(dirname)/x", "$(find-launch $(var f).yaml)"], name: c}
"""
    proc = one(text, filename=tmp_path / "main.yaml")
    assert proc.program == ["cat", f"{tmp_path}/x", str(resource_dir("launch") / "talker_listener.yaml")]


def test_unknown_substitution_and_undefined_var():
    with pytest.raises(LaunchError, match=r"unknown substitution \$\(bogus\)"):
        parse("launch:\n- node: {exec: talker, name: \"$(bogus x)\"}\n")
    with pytest.raises(LaunchError, match=r"launch argument 'nope' is not set"):
        parse("launch:\n- node: {exec: talker, name: \"$(var nope)\"}\n")
    with pytest.raises(LaunchError, match=r"unterminated substitution"):
        parse("launch:\n- node: {exec: talker, name: \"$(var x\"}\n")


# ------------------------------------------------------------------ conditions


@pytest.mark.parametrize("flag, expected", [("true", ["a", "c"]), ("0", ["b"]), ("False", ["b"]), ("1", ["a", "c"])])
def test_if_and_unless(flag, expected):
    text = f"""
launch:
- arg: {{name: on, default: "{flag}"}}
- node: {{exec: talker, name: a, if: "$(var on)"}}
- node: {{exec: talker, name: b, unless: "$(var on)"}}
- group:
    launch:
    - node: {{exec: talker, name: c}}
    if: "$(var on)"
"""
    assert [p.node_name for p in parse(text).processes] == expected


def test_condition_must_be_boolean():
    with pytest.raises(LaunchError, match=r"<string>:2:28: node 'talker': 'if' must be true or false .*got 'maybe'"):
        parse("launch:\n- node: {exec: talker, if: maybe}\n")


# ------------------------------------------------------------------ groups, namespaces, remaps


def test_group_namespaces_nest_and_are_scoped():
    text = """
launch:
- group:
  - push-ros-namespace: {namespace: left_wrist}
  - let: {name: inner, value: "yes"}
  - node: {exec: calibrator}
  - group:
    - push-ros-namespace: {namespace: deeper}
    - node: {exec: talker, namespace: sub}
    - node: {exec: listener, namespace: /absolute}
- node: {exec: talker, name: root_talker}
"""
    procs = parse(text).processes
    assert [p.fqn for p in procs] == ["/left_wrist/calibrator", "/left_wrist/deeper/sub/talker",
                                      "/absolute/listener", "/root_talker"]
    assert [p.label for p in procs][0] == "left_wrist/calibrator"
    with pytest.raises(LaunchError, match=r"launch argument 'inner' is not set"):
        parse(text.replace("root_talker", "$(var inner)"))


def test_node_command_line_follows_ros2_argument_style():
    proc = one("""
launch:
- group:
  - push-ros-namespace: {namespace: right_ankle}
  - node: {pkg: sparsemocap, exec: calibrator, name: cal, remap: [{from: raw, to: /right_ankle/raw}, {from: imu, to: imu_out}]}
""")
    assert proc.command("/tmp/p.yaml") == [
        sys.executable, "-m", "sparsemocap", "run", "calibrator", "--ros-args",
        "-r", "__node:=cal", "-r", "__ns:=/right_ankle",
        "-r", "raw:=/right_ankle/raw", "-r", "imu:=imu_out", "--params-file", "/tmp/p.yaml"]


def test_unscoped_group_and_conditional_include(tmp_path):
    (tmp_path / "inc.yaml").write_text("launch:\n- node: {exec: listener}\n")
    text = """
launch:
- arg: {name: with_inc, default: "false"}
- group:
    scoped: false
    launch:
    - push-ros-namespace: {namespace: rig}
    - let: {name: leaked, value: "yes"}
- node: {exec: talker, name: "t_$(var leaked)"}
- include: {file: inc.yaml, if: "$(var with_inc)"}
"""
    assert [p.fqn for p in parse(text, filename=tmp_path / "m.yaml").processes] == ["/rig/t_yes"]
    assert [p.fqn for p in parse(text, {"with_inc": "true"}, filename=tmp_path / "m.yaml").processes] == \
        ["/rig/t_yes", "/rig/listener"]


def test_respawn_required_output_fields():
    proc = one("launch:\n- node: {exec: talker, respawn: true, respawn_delay: 0.5, required: 1, output: log}\n")
    assert (proc.respawn, proc.respawn_delay, proc.required, proc.output) == (True, 0.5, True, "log")
    default = one("launch:\n- node: {exec: talker}\n")
    assert (default.respawn, default.respawn_delay, default.required, default.output) == (False, 0.0, False, "screen")


# ------------------------------------------------------------------ parameters


def test_params_merge_files_and_inline_in_order(tmp_path):
    (tmp_path / "a.yaml").write_text("""
/**:
  ros__parameters: {rate: 10, window: 3, gains: {kp: 1.0, ki: 0.0}}
calibrator:
  ros__parameters: {window: 5}
/right_ankle/calibrator:
  ros__parameters: {window: 99}
talker:
  ros__parameters: {topic: chatter}
""")
    (tmp_path / "b.yaml").write_text("""
/left_wrist/calibrator:
  ros__parameters: {rate: 20}
""")
    text = """
launch:
- group:
  - push-ros-namespace: {namespace: left_wrist}
  - node: {exec: calibrator, param: [{from: a.yaml}, {name: gains.ki, value: 0.5}, {from: "$(dirname)/b.yaml"}, {name: label, value: "x"}]}
"""
    proc = one(text, filename=tmp_path / "main.yaml")
    assert proc.params == {"rate": 20, "window": 5, "gains.kp": 1.0, "gains.ki": 0.5, "label": "x"}
    assert proc.params_document() == {"/left_wrist/calibrator": {"ros__parameters": proc.params}}


def test_parameter_keys_match_like_the_node_and_specific_beats_wildcard(tmp_path):
    # most specific first in the file: the ranking, not the order, decides within a file
    (tmp_path / "p.yaml").write_text("""
/x/cal: {ros__parameters: {e: 5}}
/x/*: {ros__parameters: {d: 4, e: 4}}
/**/cal: {ros__parameters: {c: 3, d: 3, e: 3}}
cal: {ros__parameters: {b: 2, c: 2, d: 2, e: 2}}
/**: {ros__parameters: {a: 1, b: 1, c: 1, d: 1, e: 1}}
/y/cal: {ros__parameters: {z: 0}}
""")
    text = """
launch:
- arg: {name: ns}
- node: {exec: calibrator, name: cal, namespace: "$(var ns)", param: [{from: p.yaml}]}
"""
    params = lambda ns: one(text, {"ns": ns}, filename=tmp_path / "m.yaml").params  # noqa: E731
    assert params("x") == {"a": 1, "b": 2, "c": 3, "d": 4, "e": 5}
    assert params("w") == {"a": 1, "b": 2, "c": 3, "d": 3, "e": 3}
    assert params("/") == {"a": 1, "b": 2, "c": 3, "d": 3, "e": 3}


def test_bad_parameter_file_is_reported_at_the_param_entry(tmp_path):
    (tmp_path / "bad.yaml").write_text("talker:\n  params: {a: 1}\n")
    with pytest.raises(LaunchError, match=r"main.yaml:2:39: node '/talker': .*bad.yaml: node entry 'talker' must hold a 'ros__parameters' mapping"):
        parse("launch:\n- node: {exec: talker, param: [{from: bad.yaml}]}\n", filename=tmp_path / "main.yaml")
    with pytest.raises(LaunchError, match=r"main.yaml:2:39: node '/talker': missing.yaml: cannot read parameter file"):
        parse("launch:\n- node: {exec: talker, param: [{from: missing.yaml}]}\n", filename=tmp_path / "main.yaml")


# ------------------------------------------------------------------ includes


def test_include_with_args_and_namespace(tmp_path):
    (tmp_path / "sensor.yaml").write_text("""
launch:
- arg: {name: site}
- arg: {name: backend, default: hid}
- node: {exec: talker, name: "driver_$(var backend)", namespace: "$(var site)"}
""")
    (tmp_path / "main.yaml").write_text("""
launch:
- include: {file: "$(dirname)/sensor.yaml", arg: [{name: site, value: left_wrist}]}
- group:
  - push-ros-namespace: {namespace: rig}
  - include: {file: sensor.yaml, arg: [{name: site, value: right_ankle}, {name: backend, value: virtual}]}
""")
    procs = parse_launch_file(tmp_path / "main.yaml", executables=EXE).processes
    assert [p.fqn for p in procs] == ["/left_wrist/driver_hid", "/rig/right_ankle/driver_virtual"]
    assert procs[1].where.endswith("sensor.yaml:5:9")
    # a command-line argument reaches included files too
    procs = parse_launch_file(tmp_path / "main.yaml", {"backend": "sim"}, executables=EXE).processes
    assert [p.node_name for p in procs] == ["driver_sim", "driver_virtual"]


def test_error_in_included_file_shows_the_chain(tmp_path):
    (tmp_path / "inner.yaml").write_text("launch:\n- node: {exec: talker, windw: 3}\n")
    (tmp_path / "mid.yaml").write_text("launch:\n- include: {file: inner.yaml}\n")
    (tmp_path / "main.yaml").write_text("launch:\n\n- include: {file: mid.yaml}\n")
    with pytest.raises(LaunchError) as info:
        parse_launch_file(tmp_path / "main.yaml", executables=EXE)
    lines = str(info.value).splitlines()
    assert lines[0].endswith("inner.yaml:2:24: node 'talker': unknown key 'windw' "
                             "(expected one of: pkg, exec, name, namespace, param, remap, respawn, respawn_delay, "
                             "required, output, env, launch-prefix, if, unless)")
    assert lines[1].startswith("  included from ") and lines[1].endswith("mid.yaml:2:12")
    assert lines[2].startswith("  included from ") and lines[2].endswith("main.yaml:3:12")


def test_include_of_an_undeclared_arg_and_cycles(tmp_path):
    (tmp_path / "inner.yaml").write_text("launch:\n- arg: {name: a, default: x}\n")
    (tmp_path / "main.yaml").write_text("launch:\n- include: {file: inner.yaml, arg: [{name: b, value: 1}]}\n")
    with pytest.raises(LaunchError, match=r"main.yaml:2:37: include: inner.yaml declares no launch argument 'b' \(it declares: a\)"):
        parse_launch_file(tmp_path / "main.yaml", executables=EXE)
    (tmp_path / "loop.yaml").write_text("launch:\n- include: {file: loop.yaml}\n")
    with pytest.raises(LaunchError, match=r"cycle of includes"):
        parse_launch_file(tmp_path / "loop.yaml", executables=EXE)
    with pytest.raises(LaunchError, match=r"include: no launch file 'nothere.yaml'"):
        parse("launch:\n- include: {file: nothere.yaml}\n", filename=tmp_path / "x.yaml")


# ------------------------------------------------------------------ structural errors


def test_unknown_key_has_file_line_col(tmp_path):
    text = "launch:\n- arg: {name: w, default: 3}\n- node:\n    exec: talker\n    name: hmm_decoder\n    windw: 100\n"
    with pytest.raises(LaunchError, match=r"^<string>:6:5: node 'hmm_decoder': unknown key 'windw'"):
        parse(text)


def test_structural_errors_name_place_expected_and_got():
    cases = [
        ("launch:\n- nod: {exec: talker}\n", r"<string>:2:3: unknown entity 'nod' \(expected one of: arg, let, push-ros-namespace, group, include, node, container, executable\)"),
        ("launch:\n- node: {exec: speaker}\n", r"<string>:2:16: node 'speaker': unknown executable 'speaker' \(known: calibrator, listener, talker\)"),
        ("launch:\n- node: {name: a}\n", r"<string>:2:9: node 'a': missing required key 'exec'"),
        ("launch:\n- node: {exec: talker, pkg: other}\n", r"pkg must be 'sparsemocap'; got 'other'"),
        ("launch:\n- node: {exec: talker}\n- node: {exec: talker}\n", r"<string>:3:9: node '/talker': a process named 'talker' is already launched at <string>:2:9"),
        ("launch:\n- node: {exec: talker, name: 9lives}\n", r"bad node name '9lives'"),
        ("launch:\n- node: {exec: talker, respawn_delay: soon}\n", r"'respawn_delay' must be a number; got 'soon'"),
        ("launch:\n- node: {exec: talker, param: {a: 1}}\n", r"<string>:2:31: node '/talker': 'param' must be a list of mappings"),
        ("launch:\n- node: {exec: talker, param: [{name: a}]}\n", r"param: missing required key 'value'"),
        ("nodes: []\n", r"<string>:1:1: unknown top-level key 'nodes'"),
        ("launch:\n- node: {exec: [talker\n", r"<string>:3:1: not valid YAML"),
        ("launch: {node: x}\n", r"launch must be a list of entities"),
        ("launch:\n- node: {exec: talker, param: [{name: a, valeu: 1}]}\n", r"<string>:2:42: node '/talker': param: unknown key 'valeu' \(expected one of: name, value\)"),
        ("launch:\n- node: {exec: talker, remap: [{from: a}]}\n", r"<string>:2:32: node '/talker': remap: missing required key 'to'"),
        ("launch:\n- arg: {name: a, choice: [{val: x}]}\n", r"arg 'a': choice: unknown key 'val'"),
        ("launch:\n- executable: {name: x}\n", r"executable: missing required key 'cmd'"),
    ]
    for text, pattern in cases:
        with pytest.raises(LaunchError, match=pattern):
            parse(text)


def test_demo_launch_file_parses():
    plan = parse_launch_file("talker_listener.yaml", executables=EXE)
    assert [p.exec_name for p in plan.processes] == ["talker", "listener"]
    assert Path(plan.file).name == "talker_listener.yaml"


def test_executable_sparsemocap_runs_this_installation():
    # `python3` on PATH may be another Python; `sparsemocap` means the launcher's own.
    proc = one('launch:\n- executable: {cmd: [sparsemocap, bag, play, run.mcap], name: player}\n')
    assert proc.program == [sys.executable, "-m", "sparsemocap", "bag", "play", "run.mcap"]
    other = one("launch:\n- executable: {cmd: \"python3 -c 'print(1)'\"}\n")
    assert other.program == ["python3", "-c", "print(1)"]
