"""Privileges are tried only when enabled, recorded granted-or-refused, and undone."""

from __future__ import annotations

import os

from hil.rt.privileges import acquire_privileges, collect_environment, preempt_model
from hil.rt.settings import RtSettings


def test_nothing_requested_nothing_done() -> None:
    st = acquire_privileges(RtSettings().without_privileges())
    assert st.as_dict() == {"requested": {}, "granted": {}, "refused": {}}


def test_each_request_is_granted_or_refused_and_undone() -> None:
    cpu = sorted(os.sched_getaffinity(0))[-1]
    before_aff = os.sched_getaffinity(0)
    before_sched = os.sched_getscheduler(0)
    s = RtSettings(cpu=cpu, priority=10)
    st = acquire_privileges(s)
    d = st.as_dict()
    assert set(d["requested"]) == {"timer_slack_ns", "mlockall", "cpu_dma_latency_us", "cpu",
                                   "sched"}
    assert set(d["granted"]) | set(d["refused"]) == set(d["requested"])
    assert not set(d["granted"]) & set(d["refused"])
    for text in d["refused"].values():
        assert "Errno" in text  # the errno text of the refusal is kept
    if "sched" in d["granted"]:
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
    st.release()
    assert os.sched_getscheduler(0) == before_sched
    assert os.sched_getaffinity(0) == before_aff


def test_refused_cpu_is_reported_not_raised() -> None:
    st = acquire_privileges(RtSettings(cpu=4095, sched_fifo=False, mlockall=False,
                                       cpu_dma_latency=False, timer_slack=False))
    assert "cpu" in st.refused and "Errno 22" in st.refused["cpu"]
    st.release()


def test_preempt_model_and_environment() -> None:
    assert preempt_model("#1 SMP PREEMPT_DYNAMIC @0") == "PREEMPT_DYNAMIC"
    assert preempt_model("#1 SMP PREEMPT_RT Tue") == "PREEMPT_RT"
    assert preempt_model("#1 SMP PREEMPT Tue") == "PREEMPT"
    assert preempt_model("#1 SMP Tue") == "none"
    env = collect_environment()
    assert env["cpu_count"] == os.cpu_count()
    assert env["involuntary_ctx_switches"] >= 0
    assert env["steal_ms"] is None or env["steal_ms"] >= 0.0
