"""Modal identification from operation: pLSCF, stabilization, LSFD, MAC/MPC, OMA half-spectra."""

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
from epicycle.pipeline.modal.mac import auto_mac, mac, mpc
from epicycle.pipeline.modal.stabilization import (
    SelectedPole,
    StabilityCriteria,
    StablePole,
    select_poles,
    stabilization,
)

__all__ = [
    "IdentifiedMode",
    "ModalResult",
    "Poles",
    "SelectedPole",
    "StabilityCriteria",
    "StablePole",
    "auto_mac",
    "correct_exponential_window",
    "half_spectra",
    "identify_matrix",
    "identify_oma",
    "lsfd",
    "mac",
    "mpc",
    "plscf",
    "select_poles",
    "split_harmonics",
    "stabilization",
]
