"""The gear-agnostic solver: implicit Newmark integration with the Woodbury update of the
time-varying springs (:mod:`.integrate`) and its compiled step kernels (:mod:`.kernels`).
"""
