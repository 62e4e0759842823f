"""The installed package carries every interface definition: each msgs/ folder of .msg files is in pyproject.toml."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_every_interface_package_is_installed_with_its_msg_files():
    setup = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {f"sparsemocap.msgs.{d.name}" for d in (ROOT / "msgs").iterdir() if d.is_dir() and any(d.glob("*.msg"))}
    assert on_disk, "no interface packages found under msgs/"
    listed = {p for p in setup["packages"] if p.startswith("sparsemocap.msgs.")}
    assert listed == on_disk, f"pyproject.toml [tool.setuptools] packages: missing {sorted(on_disk - listed)}, " \
                              f"stale {sorted(listed - on_disk)}"
    for p in on_disk:
        assert setup["package-data"].get(p) == ["*.msg"], f"pyproject.toml package-data lacks {p} = ['*.msg']"
