"""The ``launch`` verb's dry-run, argument listing and error paths (no processes started)."""

from __future__ import annotations

import shlex
import sys

import pytest

from sparsemocap.cli import main
from sparsemocap.graph.supervisor import backoff_delay, describe_exit

FILE = """
launch:
- arg: {name: trial, default: "02_02", description: "CMU trial to play", choice: [{value: "02_02"}, {value: "02_03"}]}
- arg: {name: site, description: "sensor site"}
- group:
  - push-ros-namespace: {namespace: "$(var site)"}
  - node: {exec: talker, name: drv, param: [{name: trial, value: "$(var trial)"}], remap: [{from: raw, to: /x/raw}], respawn: true, respawn_delay: 0.5}
"""


@pytest.fixture
def launch_file(tmp_path, monkeypatch):
    monkeypatch.setenv("SPARSEMOCAP_LAUNCH_EXTRA_EXECUTABLES", "talker=/nonexistent/child.py")
    path = tmp_path / "demo.yaml"
    path.write_text(FILE)
    return path


def test_launch_arguments_may_follow_the_options(launch_file, capsys):
    """`launch FILE --print site:=x`: the name:=value pairs after an option are launch arguments too."""
    assert main(["launch", str(launch_file), "trial:=02_03", "--print", "site:=left_wrist"]) == 0
    assert "/left_wrist/drv  (node 'talker'," in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:  # an unknown option is still refused
        main(["launch", str(launch_file), "--print", "--bogus", "site:=left_wrist"])
    assert exc.value.code == 2 and "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_show_args_lists_names_defaults_choices(launch_file, capsys):
    assert main(["launch", "--show-args", str(launch_file)]) == 0
    out = capsys.readouterr().out
    assert "'trial': CMU trial to play" in out
    assert "(default: '02_02')  choices: 02_02, 02_03" in out
    assert "'site': sensor site" in out and "(required)" in out


def test_show_args_lists_the_included_files_arguments_the_command_line_reaches(tmp_path, capsys):
    """As ros2 launch --show-args: arguments of included files are listed once, outermost first, except those
    the include sets itself; an include path naming an argument is followed with its default."""
    (tmp_path / "leaf_a.yaml").write_text('launch:\n- arg: {name: rate, default: "10", description: "leaf rate"}\n')
    (tmp_path / "mid.yaml").write_text(
        'launch:\n'
        '- arg: {name: kind, default: "a", description: "which leaf"}\n'
        '- arg: {name: depth, default: "1", description: "mid depth"}\n'
        '- arg: {name: fixed, default: "x", description: "set by the top file"}\n'
        '- include: {file: "$(dirname)/leaf_$(var kind).yaml"}\n')
    (tmp_path / "top.yaml").write_text(
        'launch:\n'
        '- arg: {name: depth, default: "2", description: "top depth"}\n'
        '- include:\n'
        '    file: "$(dirname)/mid.yaml"\n'
        '    arg: [{name: fixed, value: "y"}]\n')
    assert main(["launch", "--show-args", str(tmp_path / "top.yaml")]) == 0
    out = capsys.readouterr().out
    names = [line.split("'")[1] for line in out.splitlines() if line.startswith("'")]
    assert names == ["depth", "kind", "rate"]
    assert "'depth': top depth" in out and "mid depth" not in out
    for name, value in (("kind", "a"), ("rate", "10")):  # each is really a launch argument of top.yaml
        assert main(["launch", "--print", str(tmp_path / "top.yaml"), f"{name}:={value}"]) == 0
    capsys.readouterr()


def test_print_shows_resolved_processes_without_starting(launch_file, capsys):
    assert main(["launch", "--print", str(launch_file), "site:=left_wrist", "trial:=02_03"]) == 0
    out = capsys.readouterr().out
    assert "/left_wrist/drv  (node 'talker'," in out
    cmd = next(line for line in out.splitlines() if line.strip().startswith("cmd:")).split("cmd: ", 1)[1]
    assert shlex.split(cmd) == [sys.executable, "/nonexistent/child.py", "--ros-args", "-r", "__node:=drv",
                                "-r", "__ns:=/left_wrist", "-r", "raw:=/x/raw", "--params-file", "<params-file>"]
    assert "respawn: true, respawn_delay: 0.5 s" in out
    assert "/left_wrist/drv:\n      ros__parameters:\n        trial: '02_03'" in out
    assert "[launch] started" not in out


@pytest.mark.parametrize("extra, message", [
    ([], "launch argument 'site' is required"),
    (["site:=a", "tria:=1"], "unknown launch argument(s) tria given on the command line (declared: site, trial)"),
    (["site:=a", "trial:=99"], "launch argument 'trial' must be one of"),
    (["site"], "must look like name:=value"),
])
def test_errors_exit_2_with_message(launch_file, capsys, extra, message):
    assert main(["launch", str(launch_file), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.startswith("sparsemocap launch: error: ")


def test_launch_file_found_by_name_in_the_package(capsys):
    assert main(["launch", "--show-args", "talker_listener"]) == 0
    assert "'rate': talker publish rate, Hz" in capsys.readouterr().out
    assert main(["launch", "--print", "no_such_launch_file.yaml"]) == 2
    assert "no launch file 'no_such_launch_file.yaml'" in capsys.readouterr().err


def test_backoff_doubles_from_the_delay_and_is_capped():
    assert [backoff_delay(0.5, n) for n in (1, 2, 3, 4)] == [0.5, 1.0, 2.0, 4.0]
    assert backoff_delay(1.0, 20) == 30.0
    assert [backoff_delay(0.0, n) for n in (1, 2, 3)] == [0.0, 0.1, 0.2]


def test_describe_exit():
    assert describe_exit(3) == "exit code 3"
    assert describe_exit(-9) == "killed by SIGKILL"
