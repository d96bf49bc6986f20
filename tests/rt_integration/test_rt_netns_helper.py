"""The namespace helper itself: its guard, and the rule that it only ever runs ``unshare``."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from hil.testing import netns


def test_guard_refuses_the_host_namespace(tmp_path: Path) -> None:
    """The guard line of every namespace script stops it when it runs in our own namespace.

    Only the guard runs here (plain bash, no unshare, nothing opened): it must exit 97.
    """
    proc = subprocess.run(["bash", "-c", netns._guard() + "echo reached"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=10, check=False)
    assert proc.returncode == 97
    assert "reached" not in proc.stdout
    assert "private network namespace" in proc.stderr


def test_run_in_netns_is_a_private_namespace(tmp_path: Path) -> None:
    reason = netns.netns_unavailable_reason()
    if reason is not None:
        pytest.skip(f"no private network namespace: {reason}")
    proc = netns.run_in_netns("readlink /proc/self/ns/net; ip -o link show; ip route show table all "
                              "| grep 224.0.0.0/4", cwd=tmp_path, timeout_s=30)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] != netns._host_netns()
    links = [ln for ln in lines[1:] if ": " in ln and "224.0.0.0" not in ln]
    assert len(links) == 1 and " lo:" in links[0]  # nothing but lo in there
    assert "MULTICAST" in links[0] and "UP" in links[0]
    assert any("224.0.0.0/4 dev lo" in ln for ln in lines)
