"""Modal identification from operation: pLSCF, stabilization, LSFD, MAC/MPC, OMA, OBMA."""

from __future__ import annotations

from epicycle.pipeline.modal.half_spectra import correct_exponential_window, half_spectra
from epicycle.pipeline.modal.identify import (
    IdentifiedMode,
    ModalResult,
    identify_matrix,
    identify_oma,
    split_harmonics,
)
from epicycle.pipeline.modal.lscf import Poles, plscf
from epicycle.pipeline.modal.lsfd import lsfd
from epicycle.pipeline.modal.mac import auto_mac, mac, mpc, subspace_mac
from epicycle.pipeline.modal.obma import ObmaResult, identify_obma
from epicycle.pipeline.modal.order_sweeps import (
    OrderFunctions,
    Sweep,
    find_sweeps,
    merge_order_functions,
    order_functions,
)
from epicycle.pipeline.modal.stabilization import (
    SelectedPole,
    StabilityCriteria,
    StablePole,
    select_poles,
    stabilization,
)
from epicycle.pipeline.modal.sweep_bias import SweepEffect, sweep_effect

__all__ = [
    "IdentifiedMode",
    "ModalResult",
    "ObmaResult",
    "OrderFunctions",
    "Poles",
    "SelectedPole",
    "StabilityCriteria",
    "StablePole",
    "Sweep",
    "SweepEffect",
    "auto_mac",
    "correct_exponential_window",
    "find_sweeps",
    "half_spectra",
    "identify_matrix",
    "identify_obma",
    "identify_oma",
    "lsfd",
    "mac",
    "merge_order_functions",
    "mpc",
    "order_functions",
    "plscf",
    "select_poles",
    "split_harmonics",
    "stabilization",
    "subspace_mac",
    "sweep_effect",
]
