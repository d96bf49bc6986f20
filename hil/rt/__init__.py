"""hil.rt: the real-time scheduler, its privileges, per-tick recording and the deadline report.

Import the submodules (``hil.rt.scheduler``, ``hil.rt.report``, ...) directly; this package
module stays light so ``hil report`` does not pay for numba.
"""
