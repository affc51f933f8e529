"""The two interfaces every rig and every controller offer, whatever the rig.

The topic contract in Python: a :class:`Sample` is what the ``encoders`` (and,
where the rig has them, ``tachometers``) topics carry at one stamp; a command
is the ``motor_voltage`` vector. A :class:`Controller` turns samples into
commands; a :class:`Rig` takes commands and gives readings. The offline loops,
the lock-step skeleton and the nodes are written against these, so a third rig
or law adds files (its model, its law, their configs), not copies of the loops.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from rotor_base.contract import RigContract
from rotor_base.errors import ConfigError
from rotor_base.stamps import stamp_ns, stamp_seconds


@dataclass(frozen=True)
class Sample:
    """One sensor sample of a rig, in the contract's joint order: what a driver's
    ``read_sample`` returns (:mod:`rotor_driver.kit`) and what a law's ``command_for``
    takes. The one sample type of both sides of the contract.

    Attributes
    ----------
    t : float
        Sample time [s], from the header stamp (:func:`rotor_base.stamps.stamp_seconds`).
    angles : tuple of float
        Encoder angles [rad], the rig's ``encoder_joints`` in order.
    speeds : tuple of float
        Tachometer speeds [rad/s], the rig's ``tachometer_joints`` (empty if it has none).
    stamp_ns : int or None
        The exact acquisition stamp [ns] where there is one (a driver's wall-clock stamp,
        which seconds as a float cannot hold to the nanosecond; :meth:`at`); ``None``:
        the stamp of ``t``.
    """

    t: float
    angles: tuple[float, ...]
    speeds: tuple[float, ...] = ()
    stamp_ns: int | None = None

    @classmethod
    def at(cls, stamp: int, angles: Sequence[float], speeds: Sequence[float] = ()
           ) -> Sample:
        """The sample stamped ``stamp`` [ns] (a driver's; ``t`` as a controller reads it
        from the header)."""
        return cls(stamp_seconds(stamp), tuple(angles), tuple(speeds), int(stamp))

    def stamp(self) -> int:
        """The header stamp [ns]: ``stamp_ns``, or that of ``t``."""
        return self.stamp_ns if self.stamp_ns is not None else stamp_ns(self.t)


class ControlOutput(Protocol):
    """What every controller step returns (more fields per law)."""

    @property
    def voltage(self) -> tuple[float, ...]:
        """The command [V], the rig's ``command_names`` in order, within its limits."""
        ...

    @property
    def saturated(self) -> bool:
        """Whether the law asked for more than the limits."""
        ...

    @property
    def status(self) -> str:
        """``ok``, ``hold`` (bad or missing sample: last command held) or ``safe``."""
        ...


class Controller(Protocol):
    """A sample-driven control law."""

    def command_for(self, sample: Sample) -> ControlOutput:
        """The command answering ``sample``."""
        ...

    def bad_sample(self, t: float) -> ControlOutput:
        """The output for an unusable sample at ``t`` [s] (``nan`` if unknown)."""
        ...


class Reading(Protocol):
    """A rig's raw reading: its time and named fields (``ANGLES`` then ``SPEEDS``)."""

    ANGLES: ClassVar[tuple[str, ...]]
    SPEEDS: ClassVar[tuple[str, ...]]

    @property
    def t(self) -> float:
        """Rig time of the reading [s]."""
        ...


@dataclass(frozen=True)
class ControllerContext:
    """What a controller may know of the rig before the run: the contract, not the model.
    A law class takes it in its constructor, offline (``rotor_compose.simulation.any_controller.
    simulate``) and on the rig (``law_node``).

    Attributes
    ----------
    rig : str
        ``trms`` or ``heli3dof``.
    contract : rotor_base.contract.RigContract
        Joint and command names, in the order of the samples and of the command.
    sample_period : float
        Time between two samples [s].
    voltage_limits : tuple of (float, float)
        Per command entry, the lowest and highest voltage the rig applies [V].
    encoder_offsets : tuple of float
        Per encoder angle [rad]: reading + offset is the angle from the rig's zero (TRMS:
        the hover pose, pitch and yaw 0). Incremental encoders read 0 where the rig was
        switched on, which the scenario sets; a node takes these as parameters
        ``<joint>_offset`` (``pitch_offset``, ``yaw_offset``).
    scenario : object, optional
        Offline, the scenario run (a ``rotor_base.scenarios.Scenario``: name,
        duration, event time); on a node, None.
    seed : int
        The run's seed (sensor noise; 0 on a node).
    reference : object, optional
        Helicopter: the scenario's reference (a ``rotor_base.reference_model.
        ReferenceParams``: the square waves (23) and the reference model's poles), from
        which ``rotor_base.reference_model.TrackingReference`` gives the reference signals
        sample by sample, as the figures measure them; TRMS (regulation to hover): None.
    """

    rig: str
    contract: RigContract
    sample_period: float
    voltage_limits: tuple[tuple[float, float], ...]
    encoder_offsets: tuple[float, ...]
    scenario: Any = None
    seed: int = 0
    reference: Any = None


ControllerFactory = Callable[[ControllerContext], Controller]


class ControllerOutputError(TypeError):
    """A controller's answer is not a command (neither volts nor an output with ``voltage``)."""


def command_of(out: Any, t: float) -> tuple[tuple[float, ...], bool | None]:
    """The command of a law's answer to the sample at ``t`` [s], and the law's own
    saturation flag (None: it does not say).

    Raises
    ------
    ControllerOutputError
        ``out`` is neither a sequence of numbers nor has a ``voltage`` sequence (text
        included: ``"12"`` is no command of 1 V and 2 V).
    """
    volts = getattr(out, "voltage", out)
    saturated = getattr(out, "saturated", None)
    try:
        if isinstance(volts, (str, bytes)):
            raise TypeError("text")
        return tuple(float(v) for v in volts), None if saturated is None else bool(saturated)
    except (TypeError, ValueError) as err:
        raise ControllerOutputError(
            f"the answer to the sample at t = {t:.3f} s is {out!r}: expected a "
            "sequence of volts or an output with a 'voltage' sequence") from err


def load_controller(spec: str, option: str = "--controller") -> ControllerFactory:
    """The controller class (or factory) named ``module:attribute`` (``option``'s value).

    Raises
    ------
    ConfigError
        Not of that form, the module does not import, or it has no such callable.
    """
    module, sep, name = spec.partition(":")
    if not sep or not module or not name:
        raise ConfigError(f"{option} '{spec}': expected module:Class (for example "
                          "my_pkg.my_law:MyController)")
    try:
        mod = importlib.import_module(module)
    except ImportError as err:
        # The module itself not found (not one it imports): say where Python looks.
        hint = (" (its folder must be on PYTHONPATH, e.g. PYTHONPATH=. when it is here)"
                if isinstance(err, ModuleNotFoundError)
                and err.name == module.split(".", 1)[0] else "")
        raise ConfigError(f"{option} '{spec}': module '{module}' does not import: "
                          f"{err}{hint}") from err
    factory = getattr(mod, name, None)
    if not callable(factory):
        raise ConfigError(f"{option} '{spec}': '{module}' has no class or function "
                          f"'{name}'")
    return factory  # type: ignore[no-any-return]


def build_controller(controller: ControllerFactory | Controller,
                     context: ControllerContext) -> Controller:
    """The law of ``controller``: an object with ``command_for`` is the law; a class (or
    function) builds it from ``context``.

    Raises
    ------
    ConfigError
        It cannot be built from a context, or what it builds has no ``command_for``.
    """
    if isinstance(controller, type) or not hasattr(controller, "command_for"):
        try:
            law = controller(context)  # type: ignore[operator]
        except TypeError as err:
            raise ConfigError(f"controller {controller!r} cannot be built from a "
                              f"ControllerContext: {err}") from err
    else:
        law = controller
    if not callable(getattr(law, "command_for", None)):
        raise ConfigError(f"controller {controller!r} built {law!r}, which has no "
                          "command_for(sample) method")
    return law  # type: ignore[no-any-return]


def _parts(reading: Reading) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return (tuple(float(getattr(reading, n)) for n in reading.ANGLES),
            tuple(float(getattr(reading, n)) for n in reading.SPEEDS))


def as_sample(t: float, reading: Reading) -> Sample:
    """The :class:`Sample` of ``reading`` stamped ``t`` [s] (the offline loops')."""
    return Sample(t, *_parts(reading))


def sample_at(stamp: int, reading: Reading) -> Sample:
    """The :class:`Sample` of ``reading`` stamped ``stamp`` [ns] (the plant node's and the
    UDP firmware's): the one conversion of a rig's reading, by its ``ANGLES`` and
    ``SPEEDS``."""
    return Sample.at(stamp, *_parts(reading))


class Rig(Protocol):
    """What the plant core needs from an emulated rig (state, time, inputs, readings)."""

    @property
    def t(self) -> float:
        """Rig time [s]."""
        ...

    @property
    def voltage(self) -> tuple[float, ...]:
        """The voltages held now [V], after clamping."""
        ...

    @property
    def voltage_limits(self) -> tuple[tuple[float, float], ...]:
        """Per command entry, the (lowest, highest) voltage [V] the rig takes (the driver
        kit's shell clamps to these, docs/drivers.md)."""
        ...

    def set_voltage(self, *values: float) -> bool:
        """Apply the command [V] (clamped to the rig's limits); True if it was clamped."""
        ...

    def advance(self, dt: float, max_step: float) -> None:
        """Integrate ``dt`` [s] of rig time in steps of at most ``max_step`` [s]."""
        ...

    def read(self) -> Reading:
        """The sensors' reading now (noise, quantisation; before injected faults)."""
        ...


def check_arity(values: Sequence[float], names: Sequence[str]) -> None:
    """Raise ``TypeError`` unless there is one value per name (a caller's slip, not input)."""
    if len(values) != len(names):
        raise TypeError(f"{len(values)} values for {len(names)} inputs {tuple(names)}")
