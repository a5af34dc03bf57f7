"""The iterative learning updates between trials and the shaped reference a trial plays.

The learned signal is a correction :math:`u` of the reference position (the serial
arrangement, ``docs/learning.md``); the update after trial :math:`k` is

.. math::

    u_{k+1} = Q\\,[\\,u_k - L\\, e_k\\,], \\qquad L = \\gamma z^{p},

with :math:`e = q^{true} - q^{ref}` (the project's sign), :math:`Q` the zero-phase low-pass
(a Butterworth run forward and backward, :func:`scipy.signal.filtfilt`) and :math:`L` a gain
with a lead of :math:`p` samples (non-causal in time, causal in trials).  ``IterativeLearning``
applies :math:`L` per axis; ``CrossCoupledILC`` in the path frame of Eq. 15
(:func:`components.contour.frame_errors`, the frame of
:func:`orchestration.results.metrics.reference_frame`): the normal error with
:math:`\\gamma_n`, the tangential with :math:`\\gamma_t`, mapped back with :math:`J^T`.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, replace

import numpy as np
import pandas as pd

from components.common.errors import ContouringError
from components.contour import frame_errors
from components.roles import AXES
from orchestration.results.metrics import reference_frame
from trajectory.table import ReferenceTable

#: The learning blocks between trials, by name (``--learn``).
ILC_BLOCKS = ("IterativeLearning", "CrossCoupledILC")
#: The metadata key of a shaped table: the reference it was learned on.
LEARNED = "learned"


class LearningError(ContouringError, ValueError):
    """A learning design or a learned table that cannot be used; the message names it."""


@dataclass(frozen=True)
class LearningDesign:
    """The learning filter and Q of ``docs/learning.md`` (L2), (L3).

    Parameters
    ----------
    block : str
        ``"IterativeLearning"`` (per axis) or ``"CrossCoupledILC"`` (the path frame).
    gamma : float
        The learning gain of the per-axis block (1).
    gamma_n, gamma_t : float
        The cross-coupled block's gains on the normal and tangential error (1).
    lead : int
        The phase lead :math:`p` [samples].
    q_cutoff : float
        The Butterworth's cutoff [Hz] (one pass; forward and backward it is -6 dB there).
    q_order : int
        The Butterworth's order (each pass).
    gamma_first : float or None
        The gain of the first update (after trial 0, where :math:`u_0 = 0`: nothing learned
        yet to keep), in place of ``gamma`` (the cross-coupled block: in place of
        ``gamma_n``, ``gamma_t`` scaled alike); ``None``: ``gamma`` from the first update on.
        (L2) revised: the later gain sets the floor (the encoder's noise re-injected), the
        first only how far trial 1 gets.
    pad : str
        How Q extends the ends (:func:`zero_phase`): ``"even"`` (mirrored) or ``"odd"``
        (scipy's default, issue 28's baseline).
    filter_u : bool
        ``True``: :math:`u_{k+1} = Q[u_k - L e_k]` (Bristow et al.'s form, robust: what Q
        removes decays); ``False``: :math:`u_{k+1} = u_k - Q[L e_k]` (Q on the increment
        only, the form of issue 28's baseline; (L1) is then :math:`|1 - Q L T| < 1`).
    """

    block: str = "IterativeLearning"
    gamma: float = 0.7
    gamma_n: float = 0.7
    gamma_t: float = 0.7
    lead: int = 0
    q_cutoff: float = 500.0
    q_order: int = 4
    filter_u: bool = True
    gamma_first: float | None = 1.0
    pad: str = "even"

    def __post_init__(self) -> None:
        if self.block not in ILC_BLOCKS:
            raise LearningError(f"block must be one of {list(ILC_BLOCKS)}, got {self.block!r}")
        for name in ("gamma", "gamma_n", "gamma_t", "gamma_first"):
            value = getattr(self, name)
            if name == "gamma_first" and value is None:
                continue
            if not (isinstance(value, float | int) and 0 < value <= 2):
                raise LearningError(f"{name} must be a gain in (0, 2], got {value!r}")
        if not (isinstance(self.lead, int) and 0 <= self.lead <= 50):
            raise LearningError(f"lead must be a whole number of samples in 0 .. 50, got {self.lead!r}")
        if not (isinstance(self.q_cutoff, float | int) and self.q_cutoff > 0):
            raise LearningError(f"q_cutoff must be a positive frequency in Hz, got {self.q_cutoff!r}")
        if self.pad not in ("even", "odd"):
            raise LearningError(f"pad must be 'even' or 'odd', got {self.pad!r}")
        if self.q_order not in (1, 2, 3, 4):
            raise LearningError(f"q_order must be 1 .. 4, got {self.q_order!r}")

    def for_update(self, k: int) -> LearningDesign:
        """The design of the update after trial ``k`` (0: the first, ``gamma_first``)."""
        if k != 0 or self.gamma_first is None:
            return self
        g = float(self.gamma_first)
        if self.block == "CrossCoupledILC":
            return replace(self, gamma_n=g, gamma_t=self.gamma_t * g / self.gamma_n,
                           gamma_first=None)
        return replace(self, gamma=g, gamma_first=None)

    def describe(self) -> dict:
        """The design as recorded beside the results (units in the keys' docs)."""
        return {**asdict(self), "units": {"q_cutoff": "Hz", "lead": "samples"}}


def butterworth(design: LearningDesign, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The one-pass Butterworth ``(b, a)`` of Q at the sample period ``h`` [s]."""
    from scipy.signal import butter

    nyquist = 0.5 / h
    if design.q_cutoff >= nyquist:
        raise LearningError(f"q_cutoff must be below the Nyquist frequency {nyquist:g} Hz, "
                            f"got {design.q_cutoff!r}")
    return butter(design.q_order, design.q_cutoff / nyquist)


#: The samples mirrored at each end before Q (20 ms at 10 kHz: a few of Q's time constants).
PADLEN = 200


def zero_phase(x: np.ndarray, design: LearningDesign, h: float) -> np.ndarray:
    """Q of (L3): ``x`` (samples along axis 0) filtered forward and backward (no phase).

    The ends are mirrored (``padtype="even"``, :data:`PADLEN` samples): the odd extension
    (scipy's default) keeps the raw end sample in the output, and at the start that sample
    is the encoder's quantization error alone (the plant starts on the reference at rest),
    which the next trial then played as a step: on the paper circle the max |e_contour| at
    the start rose to 0.13 um at trial 10, against 0.04 um with the mirror."""
    from scipy.signal import filtfilt

    b, a = butterworth(design, h)
    x = np.asarray(x, float)
    if design.pad == "odd":  # scipy's default extension and length (issue 28's baseline)
        return filtfilt(b, a, x, axis=0)
    return filtfilt(b, a, x, axis=0, padtype="even", padlen=min(len(x) - 1, PADLEN))


def lead(e: np.ndarray, p: int) -> np.ndarray:
    """:math:`z^p e`: ``e`` advanced by ``p`` samples, its last value held (axis 0)."""
    if p == 0:
        return e
    return np.concatenate([e[p:], np.repeat(e[-1:], p, axis=0)], axis=0)


def update(u: np.ndarray, e: np.ndarray, design: LearningDesign, table: ReferenceTable,
           k: int | None = None) -> np.ndarray:
    """:math:`u_{k+1} = Q[u_k - L e_k]` for ``u``, ``e`` of shape ``(samples, 2)`` [m].

    ``table`` is the original reference (the cross-coupled block's frame, Eq. 15, from its
    velocity, held below the contour controller's ``v_min`` like the controller holds it);
    ``k`` the trial just run (0: the first update takes ``design.gamma_first``); ``None``:
    the design's gains as they are.
    """
    if k is not None:
        design = design.for_update(k)
    e = lead(np.asarray(e, float), design.lead)
    if design.block == "CrossCoupledILC":
        nx, ny = reference_frame(table.data["v_ref.x"].to_numpy(), table.data["v_ref.y"].to_numpy())
        none = (nx == 0) & (ny == 0)  # before the first frame: the per-axis update
        nx, ny = np.where(none, 1.0, nx), np.where(none, 0.0, ny)
        e_n, e_t = frame_errors(nx, ny, e[:, 0], e[:, 1])
        ln, lt = design.gamma_n * e_n, design.gamma_t * e_t
        le = np.column_stack([nx * ln - ny * lt, ny * ln + nx * lt])  # J^T [ln lt]
    else:
        le = design.gamma * e
    h = float(table.data["t"].iloc[1] - table.data["t"].iloc[0])
    if design.filter_u:
        return zero_phase(u - le, design, h)
    return u - zero_phase(le, design, h)


def fingerprint(table: ReferenceTable) -> str:
    """A short digest of the reference positions (which reference a learned table is of)."""
    q = np.ascontiguousarray(table.data[["q_ref.x", "q_ref.y"]].to_numpy(float))
    return hashlib.sha256(q.tobytes()).hexdigest()[:16]


def shaped(table: ReferenceTable, u: np.ndarray, name: str) -> ReferenceTable:
    """The reference a trial plays: ``q_ref + u`` with ``v``, ``a`` re-derived.

    :math:`v_{cmd} = v_{ref} + \\dot u`, :math:`a_{cmd} = a_{ref} + \\ddot u` by central
    differences (:func:`numpy.gradient`, second order inside, one-sided at the ends); the
    paper's look-ahead is applied to them as to any reference.  The metadata names the
    original reference (``name``) and its :func:`fingerprint`.
    """
    h = float(table.data["t"].iloc[1] - table.data["t"].iloc[0])
    u = np.asarray(u, float)
    data = table.data.copy()
    for i, a in enumerate(AXES):
        du = np.gradient(u[:, i], h)
        data[f"q_ref.{a}"] = data[f"q_ref.{a}"].to_numpy() + u[:, i]
        data[f"v_ref.{a}"] = data[f"v_ref.{a}"].to_numpy() + du
        data[f"a_ref.{a}"] = data[f"a_ref.{a}"].to_numpy() + np.gradient(du, h)
    meta = {**table.metadata, LEARNED: {"reference": name, "fingerprint": fingerprint(table)}}
    return ReferenceTable(data, meta)


def correction_frame(table: ReferenceTable, u: np.ndarray) -> pd.DataFrame:
    """The learned signal as a tidy table: ``t`` [s], ``u.x``, ``u.y`` [m]."""
    return pd.DataFrame({"t": table.data["t"].to_numpy(), "u.x": u[:, 0], "u.y": u[:, 1]})


def check_learned(learned: ReferenceTable, table: ReferenceTable, name: str) -> None:
    """Refuse a learned table that is not of ``table`` (named ``name``), naming both."""
    info = learned.metadata.get(LEARNED)
    if not info:
        raise LearningError("the learned table has no record of the reference it was learned "
                            "on (it was not written by contouring learn)")
    if info.get("fingerprint") != fingerprint(table) or len(learned.data) != len(table.data):
        raise LearningError(f"the learned table was learned on the reference "
                            f"{info.get('reference')!r}, not on {name!r}")
