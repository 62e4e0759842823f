"""``sparsemocap run EXEC --help``: the executable's manual and the parameters the node really declares."""

import os
import subprocess
import sys

import pytest

from sparsemocap.graph.args import NodeOptions
from sparsemocap.graph.cli import declared_parameters, load_executable, node_help
from sparsemocap.nodes import EXECUTABLES


@pytest.mark.parametrize("name", ["talker", "listener", "calibrator", "wiimote_driver"])
def test_listed_parameters_are_the_ones_a_running_node_declares(name, graph):
    # the help reads the code without a graph; a node built on a real graph is the independent truth
    node = load_executable(name)(options=NodeOptions(graph=graph))
    try:
        running = node.get_parameters()
    finally:
        node.destroy_node()
    listed = declared_parameters(load_executable(name))
    assert [n for n, _, _ in listed] and sorted(n for n, _, _ in listed) == sorted(running)
    for pname, default, _ in listed:
        assert default == repr(running[pname]), pname  # no override given: the value is the default


@pytest.mark.parametrize("name", sorted(EXECUTABLES))
def test_every_executable_has_a_help_with_usage_and_manual(name):
    text = node_help(name)
    assert text.startswith(f"usage: sparsemocap run {name} [--ros-args]")
    assert len(text.splitlines()) > 3


def test_help_from_the_command_line_exits_0_without_a_daemon(tmp_path):
    env = {**os.environ, "SPARSEMOCAP_GRAPH": f"ipc://{tmp_path}/no-daemon-here"}
    out = subprocess.run([sys.executable, "-m", "sparsemocap", "run", "calibrator", "--ros-args", "-p", "site:=x",
                          "--help"], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert "usage: sparsemocap run calibrator" in out.stdout
    assert "warmup = 100" in out.stdout and "samples discarded before the window" in out.stdout


def test_help_of_an_unknown_executable_is_a_configuration_error():
    out = subprocess.run([sys.executable, "-m", "sparsemocap", "run", "no_such_node", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 78
    assert "unknown executable 'no_such_node'" in out.stderr and "hmm_decoder" in out.stderr
