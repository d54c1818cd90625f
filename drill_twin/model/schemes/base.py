"""The torsion-scheme interface: what the `Simulator` asks of a scheme, and nothing else.

A scheme owns the torsional state of the string (and the bit's axial state and the rock surface,
which its compiled driver advances with the torsion) and advances it; the `Simulator` owns time,
commands, the top drive's mode, checks and sampling, and asks the scheme only through this class.
After scipy.integrate's `OdeSolver`: a new scheme is a subclass in a module of its own under
`drill_twin/model/schemes/` plus one line in `SCHEMES` (`schemes/__init__.py`).

The subclass contract
---------------------
Class attributes:

* ``name``: the value of the ``torsion_scheme`` parameter that selects it;
* ``models``: the models it steps, e.g. ``('M2',)``; M1 is always stepped by 'elements' (its
  one-element chain);
* ``fixed_step``: True if the state exists only at multiples of a fixed step (`max_step`): the
  simulator then advances whole steps and interpolates outputs between them; False if any step
  up to `max_step` is allowed;
* ``step_key``: the parameter that sets the step (refined by convergence studies);
* ``modes``: 'continuous' (the scheme steps the continuous string exactly: its natural
  frequencies are the continuous ones, up to `grid_points`) or 'chain' (those of `chain()`).

Methods: ``__init__(params, start, perturbation)`` (the state at t = 0, `start` one of
`STARTS`), `advance` (the compiled driver), `profile`, `string_energy`, `node_inertia`,
`node_torques`, `rock_surface`, `set_damping`, and the class methods `step_for` and
`grid_points`. Properties: `max_step`, `top_inertia`, `axial`, `bit_angle`. With defaults a
scheme may keep: `stuck` (the nodes side friction holds still; none without side friction) and
`own_drive` (False: the scheme runs no drive law of its own) and `follow_speed` (None: no
compiled loop over imposed speeds; `Simulator.follow_speed` then steps sample by sample).

Output rows: `advance` writes every column of `signals.SIGNALS` by name (each scheme's row
writer assigns ``out[row, column(name)]`` once per signal, `test_schemes` checks that no column
is left unwritten), so a new output is a row in `signals.py` plus a line in each row writer.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from drill_twin.model.params import Params

__all__ = ['TorsionScheme', 'STARTS', 'TOP_SPEED', 'TOP_INERTIA', 'TOP_DAMPER']

#: initial conditions every scheme offers: 'paper' (17)-(19), 'nominal' (10)-(16)
STARTS = ('paper', 'nominal')
#: top boundary modes: imposed speed (the paper's ideal drive), the top-drive inertia under a
#: held motor torque, the matched damper of impedance matching
TOP_SPEED, TOP_INERTIA, TOP_DAMPER = 0, 1, 2


class TorsionScheme(ABC):
    """One torsion scheme with its state (module docstring: the subclass contract)."""

    name: ClassVar[str]
    models: ClassVar[tuple[str, ...]]
    fixed_step: ClassVar[bool]
    step_key: ClassVar[str]
    modes: ClassVar[str]

    def __init__(self, params: Params, start: str = 'paper', perturbation: float = 0.0) -> None:
        self.params = params

    # -- facts of the parameters, before a state exists -----------------------------------------
    @classmethod
    @abstractmethod
    def step_for(cls, params: Params) -> float:
        """Return the step the scheme would take for `params` [s] (`max_step`), without a state."""

    @classmethod
    def grid_points(cls, params: Params) -> int:
        """Points along the string below the top (the natural frequencies it can carry)."""
        raise NotImplementedError

    @classmethod
    def describe(cls, params: Params) -> str:
        """Return a few words for titles: the scheme's name and its resolution."""
        return cls.name

    # -- the state --------------------------------------------------------------------------------
    @property
    @abstractmethod
    def max_step(self) -> float:
        """The step [s]: exact with `fixed_step`, else the largest stable one."""

    @property
    @abstractmethod
    def top_inertia(self) -> float:
        """The inertia the top drive's kinetic energy counts [kg m^2]."""

    @property
    @abstractmethod
    def axial(self) -> np.ndarray:
        """The scalar state [t, U, v, d, W, T] (SI), updated in place by `advance`."""

    @property
    @abstractmethod
    def bit_angle(self) -> float:
        """The bit's angle now [rad]."""

    @abstractmethod
    def advance(self, n_steps: int, dt: float, top_mode: int, command: float, W0: float,
                out: np.ndarray, out_every: int, last: np.ndarray) -> int:
        """Advance `n_steps` steps of `dt` [s] (= `max_step` with `fixed_step`) in place.

        `command` per `top_mode` (TOP_SPEED: the top-drive speed [rad/s]; TOP_INERTIA: the motor
        torque [N m]; TOP_DAMPER: the damper's reference speed [rad/s]) and the weight on bit W0
        [N] are held over the call. A row of outputs (the columns of `signals.SIGNALS`) goes into
        `out` every `out_every` steps, the outputs of the state reached into `last` (1 row).
        Returns the steps completed: fewer than `n_steps` when the state stopped being finite or
        the bit turned a whole blade sector in one step (`last` holds that state).
        """

    @abstractmethod
    def set_damping(self, damping: float) -> None:
        """Set the matched damper's impedance for TOP_DAMPER [N m s/rad]."""

    @abstractmethod
    def rock_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the rock surface state (surf, cut) of `cutting`."""

    @abstractmethod
    def profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x [m], omega [rad/s], tau [N m]) at the scheme's nodes now, x down from the top.

        tau = G J dPhi/dx (negative while the drive twists the string).
        """

    def stuck(self) -> np.ndarray:
        """Boolean mask at the `profile` nodes: True where side friction holds the node still now.

        The default: no side friction, so no node is held (all False).
        """
        return np.zeros(len(self.profile()[0]), dtype=bool)

    def follow_speed(self, speeds: np.ndarray, sample_dt: float, target: float, tol: float,
                     W0: float, limits: np.ndarray, max_depth: float, prev: np.ndarray,
                     last: np.ndarray, rows: np.ndarray) -> tuple[int, float, int, int] | None:
        """Impose `speeds` [rad/s] sample by sample in one compiled call; None: not offered.

        The fast path of `Simulator.follow_speed` for a `fixed_step` scheme, equal bit for bit
        to its loop of `step` under TOP_SPEED: the time asked for, `target` [s], grows by
        `sample_dt` per sample; the grid advances to the first grid time at or after it (to
        `tol` of a step) with `speeds[k]` held; ``rows[k]`` is the output row interpolated
        there from `prev` (the grid state before the last step) and `last`. After every
        advance it checks what `Simulator` checks: finiteness, |omega|, |v|, |U| within
        `limits` and the bit no deeper than `max_depth` [m] below the rock it meets. Returns
        (samples done, target, steps asked, steps done) of the last advance: fewer samples when
        a check failed (`last` then holds the state that failed it). The default offers none.
        """
        return None

    @property
    def own_drive(self) -> bool:
        """Tell whether the scheme runs the top drive's law itself under TOP_INERTIA.

        A well's ``drive:`` PI: the motor-torque command of `advance` is then not used. Default
        False.
        """
        return False

    @abstractmethod
    def string_energy(self) -> float:
        """Kinetic + elastic energy of the string and the bit's inertia now [J]."""

    @abstractmethod
    def top_speed(self) -> float:
        """Return the top's angular speed now [rad/s]."""

    @property
    @abstractmethod
    def node_inertia(self) -> np.ndarray:
        """The inertia lumped at the nodes below the top that `node_torques` balances [kg m^2]."""

    @abstractmethod
    def node_torques(self, T: float) -> np.ndarray:
        """Net torque on each node below the top now [N m], with the torque on bit `T` [N m]."""
