"""Free vibration with mean mesh stiffness: natural frequencies, multiplicity, R/T/P type.

Solves (K̄ − ω²M)φ = 0 with ``scipy.linalg.eigh`` (M-orthonormal modes). Lin & Parker (1999,
J. Vib. Acoust. 121) show that an equally spaced planetary set has rotational modes (simple),
translational modes (double) and planet modes (multiplicity N − 3, only for N ≥ 4, central
members still). The type is read from each eigenspace's shape, not from its multiplicity:
the kinetic energy of the central members (sun, ring, carrier of every set) is split into
rotation (u, with axial z: the rotational–axial family of the 3d model, Eritenel & Parker 2009,
J. Sound Vib. 325) and translation (x, y, with tilts rx, ry: the translational–tilting
family); a mode whose central members hold less than ``still_tol`` of its energy is a planet
mode. Energies are summed over the degenerate eigenvectors, which makes the result
independent of the basis chosen inside an eigenspace.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from epicycle.config import GearboxConfig
from epicycle.models.lpm.assembly import Assembly, assemble
from epicycle.models.lpm.params import Variant, model_params
from epicycle.threads import single_thread_blas

FloatArray = NDArray[np.float64]
ROTATIONAL_SLOTS = ("u", "z")
#: Multiplicity of an R or T mode of an equally spaced set (Lin & Parker 1999): a larger one is
#: an accidental coincidence (the two sets' twins of the bench) and counts as several modes.
NATURAL_MULTIPLICITY = {"R": 1, "T": 2}
TRANSLATIONAL_SLOTS = ("x", "y", "rx", "ry")


@dataclass(frozen=True)
class Mode:
    """One distinct natural frequency.

    ``energy`` maps ``"<set>.<body>"`` to its share of the kinetic energy (sums to 1);
    ``shapes`` holds the M-orthonormal eigenvectors (reduced coordinates, one per column).
    """

    frequency_hz: float
    multiplicity: int
    type: str
    energy: dict[str, float]
    shapes: FloatArray = field(repr=False)

    def to_json_dict(self) -> dict[str, Any]:
        """``{"frequency_hz", "multiplicity", "type"}``."""
        return {
            "frequency_hz": self.frequency_hz,
            "multiplicity": self.multiplicity,
            "type": self.type,
        }


@dataclass(frozen=True)
class Modes:
    """Result of :func:`modal`: rigid-body mode count and the elastic modes by frequency."""

    rigid_body_modes: int
    modes: tuple[Mode, ...]
    dof: int

    def to_json_dict(self) -> dict[str, Any]:
        """The ``epicycle modal --json`` object."""
        return {
            "rigid_body_modes": self.rigid_body_modes,
            "modes": [m.to_json_dict() for m in self.modes],
        }

    def expanded(self) -> list[int]:
        """Index of each mode, repeated when it holds coincident modes of its type.

        A 2-fold R eigenspace (or a 4-fold T one) is two modes that happen to share a frequency
        within the grouping tolerance — on the bench, the twins of the two nearly identical
        sets — so pairing and counting see it twice (:data:`NATURAL_MULTIPLICITY`).
        """
        out: list[int] = []
        for i, m in enumerate(self.modes):
            natural = NATURAL_MULTIPLICITY.get(m.type, m.multiplicity)
            out += [i] * max(1, m.multiplicity // natural)
        return out

    def typed_frequencies(self) -> list[tuple[float, str]]:
        """(Hz, type) of every mode, coincident modes repeated (:meth:`expanded`)."""
        return [(self.modes[i].frequency_hz, self.modes[i].type) for i in self.expanded()]

    def frequencies_hz(self, kind: str | None = None) -> list[float]:
        """Distinct frequencies (Hz), optionally of one type (``"R"``, ``"T"``, ``"P"``)."""
        return [m.frequency_hz for m in self.modes if kind is None or m.type == kind]


def _body_energy(asm: Assembly, shapes: FloatArray) -> tuple[dict[str, float], float, float]:
    """Kinetic-energy shares per body and the central rotational/translational shares."""
    full = asm.T @ shapes
    e = (asm.mass_full[:, None] * full**2).sum(axis=1)
    total = float(e.sum()) or 1.0
    per_body: dict[str, float] = {}
    rot = trans = 0.0
    for name, value in zip(asm.dof_names, e / total, strict=True):
        set_name, body, slot = name.split(".")
        key = f"{set_name}.{body}"
        per_body[key] = per_body.get(key, 0.0) + float(value)
        if body.startswith("planet"):
            continue
        if slot in ROTATIONAL_SLOTS:
            rot += float(value)
        else:
            trans += float(value)
    return per_body, rot, trans


def classify(
    asm: Assembly, shapes: FloatArray, still_tol: float = 1e-6
) -> tuple[str, dict[str, float]]:
    """R, T or P of one eigenspace (module docstring) and its per-body energy shares."""
    per_body, rot, trans = _body_energy(asm, shapes)
    if rot + trans < still_tol:
        return "P", per_body
    return ("R" if rot >= trans else "T"), per_body


def _group(freqs: FloatArray, rel_tol: float) -> list[list[int]]:
    groups: list[list[int]] = []
    for i, f in enumerate(freqs):
        if groups and abs(f - freqs[groups[-1][0]]) <= rel_tol * max(abs(f), 1.0):
            groups[-1].append(i)
        else:
            groups.append([i])
    return groups


def modes_of(
    asm: Assembly, K: FloatArray | None = None, *, rel_tol: float = 1e-6, rigid_tol: float = 1e-6
) -> Modes:
    """Modes of an assembly (mean stiffness unless ``K`` is given).

    Eigenvalues below ``rigid_tol``·ω_max (in ω) are rigid-body modes; frequencies within
    ``rel_tol`` of each other form one degenerate mode.

    Parameters
    ----------
    asm : Assembly
        The assembled matrices (mass, mean stiffness, DOF labels).
    K : ndarray, optional
        Stiffness matrix to use instead of the mean one, N/m.
    rel_tol : float
        Relative frequency difference below which modes are one degenerate mode.
    rigid_tol : float
        Fraction of the largest ω below which an eigenvalue is a rigid-body mode.
    """
    K = asm.K_mean if K is None else K
    lam, phi = scipy.linalg.eigh(0.5 * (K + K.T), asm.M)
    omega = np.sqrt(np.clip(lam, 0.0, None))
    rigid = omega < rigid_tol * omega.max()
    freqs = omega[~rigid] / (2 * np.pi)
    phi = phi[:, ~rigid]
    out = []
    for g in _group(freqs, rel_tol):
        shapes = phi[:, g]
        kind, energy = classify(asm, shapes)
        out.append(Mode(float(freqs[g].mean()), len(g), kind, energy, shapes))
    return Modes(int(rigid.sum()), tuple(out), asm.n_dof)


def modal(
    cfg: GearboxConfig, *, variant: Variant | None = None, bench: bool | None = None
) -> Modes:
    """Natural frequencies and mode types of the configured LPM (mean mesh stiffness).

    Parameters
    ----------
    cfg : GearboxConfig
        Config with ``[gearbox]`` (``[lpm]`` optional: default model).
    variant : {"planar", "3d", "torsional"}, optional
        Overrides ``[lpm] dof``.
    bench : bool, optional
        Back-to-back bench (default: when ``[lpm.bench]`` exists).
    """
    with single_thread_blas():
        return modes_of(assemble(model_params(cfg, variant=variant, bench=bench)))


def gyroscopic_frequencies_hz(asm: Assembly, carrier_rad_per_s: float) -> FloatArray:
    """Natural frequencies (Hz) with the carrier-frame gyroscopic and centripetal terms.

    Eigenvalues ±iω of the undamped first-order form of M q̈ + Ω·G q̇ + (K̄ − Ω²·K_Ω) q = 0
    (Lin & Parker 1999, §5: translational pairs split as Ω grows); rigid-body roots dropped.
    """
    n = asm.n_dof
    K = asm.K_mean - carrier_rad_per_s**2 * asm.K_omega
    Minv = np.linalg.inv(asm.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -carrier_rad_per_s * Minv @ asm.G]])
    omega = np.abs(np.linalg.eigvals(A).imag)
    omega = np.sort(omega[omega > 1e-6 * omega.max()])[::2]  # each ω appears as ±iω
    return np.asarray(omega / (2 * np.pi), dtype=np.float64)
