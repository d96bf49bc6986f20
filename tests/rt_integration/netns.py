"""The private-network-namespace harness (``unshare -n``) lives in :mod:`hil.testing.netns`,
shared with ``scripts/bench_rt.py``; the tests import it from here."""

from hil.testing.netns import GROUP, SETUP, netns_unavailable_reason, run_in_netns

__all__ = ["GROUP", "SETUP", "netns_unavailable_reason", "run_in_netns"]
