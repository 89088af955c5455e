"""What a controller kind is: its parameters, their flat vector (what tuners see), its kernel.

A `ControllerKind` is everything the rest of the project asks about a kind of controller:
its name and label, its parameter dataclass, the `Layout` of its vector (names, bounds,
log scale), the compiled kernel it runs on (``HYBRID``, ``PID``, ``MODEL``, ``SMC`` of
`fohflc_gym.control.kernels`) and how its parameters are packed for it, its paper and
default parameters, and whether it takes `fohflc_gym.control.options.OperatorOptions`.
Register one with `fohflc_gym.control.register` and the evaluator, the tuning objective,
the envs, the policies (`agents`) and the command line all know it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from numbers import Real
from typing import Any

import numpy as np

from fohflc_gym import validation as check
from fohflc_gym.control.kernels import KERNEL_NAMES, KERNELS, Packed
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions

GAIN_BOUNDS = (1e-4, 300.0)
ORDER_BOUNDS = (1e-4, 0.9999)


def refuse_non_real(obj, names) -> None:
    """ValueError naming the first field of ``obj`` among ``names`` that is not a real number."""
    # str, complex, None and bool would otherwise pass or fail with an error naming no field
    # (np.isfinite("1") raises TypeError; True counts as 1).
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = v[()]
        if not isinstance(v, Real) or isinstance(v, (bool, np.bool_)):
            raise ValueError(f"{name} must be a real number, got {v!r}")


def check_gains(obj, names) -> None:
    """Each of ``names`` a finite real number >= 0 (the gains of every kind)."""
    refuse_non_real(obj, names)
    for name in names:
        v = getattr(obj, name)
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"gain {name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True)
class Layout:
    """How a controller kind maps to a flat parameter vector (what tuners see).

    Parameters
    ----------
    kind
        the kind's name (``"fohflc"``, ``"iohflc"``, ``"pid"``, ...)
    names
        vector entries in order
    bounds
        (d, 2) lower/upper bounds
    log_scale
        (d,) True where the tuner should search in log10 space
    params_class
        the parameter dataclass a vector becomes (`to_params`)
    """

    kind: str
    names: tuple[str, ...]
    bounds: np.ndarray
    log_scale: np.ndarray
    params_class: type | None = field(default=None, compare=False)

    @classmethod
    def of(cls, kind: str, names: tuple[str, ...], params_class: type,
           linear: tuple[str, ...] = (), linear_bounds=ORDER_BOUNDS,
           gain_bounds=GAIN_BOUNDS) -> Layout:
        """Gains log-scaled over ``gain_bounds``; the names in ``linear`` (fractional orders)
        linear over ``linear_bounds``."""
        b = np.array([linear_bounds if n in linear else gain_bounds for n in names],
                     dtype=np.float64)
        return cls(kind, tuple(names), b, np.array([n not in linear for n in names]),
                   params_class)

    @property
    def dim(self) -> int:
        return len(self.names)

    def check(self, x, name: str = "x") -> np.ndarray:
        """Validate one vector (d,) or a population (n, d); returns a float64 array.

        Entries that are not real numbers (``str``, ``bool``, ``complex``, ``None``, which
        NumPy would cast silently or drop the imaginary part of) raise ``ValueError`` naming
        ``name``, as do another shape and NaN or inf.
        """
        a = check.array(name, x, finite=False,
                        what=f"real numbers ({', '.join(self.names)})")
        if a.shape[-1:] != (self.dim,) or a.ndim not in (1, 2):
            raise ValueError(f"{name} for {self.kind} must have shape ({self.dim},) or "
                             f"(n, {self.dim}) ({', '.join(self.names)}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} for {self.kind} must be finite")
        return a

    def to_params(self, x, template=None):
        """The parameters of vector ``x``; fields not in the vector come from ``template``
        (a parameter set of this kind) or the class defaults."""
        v = self.check(x)
        if v.ndim != 1:
            raise ValueError(f"x must be one vector of shape ({self.dim},), got {v.shape}")
        d = dict(zip(self.names, (float(t) for t in v), strict=True))
        if template is not None:
            return dataclasses.replace(template, **d)
        return self.params_class(**d)

    def to_vector(self, p) -> np.ndarray:
        return np.array([getattr(p, n) for n in self.names], dtype=np.float64)


@dataclass(frozen=True)
class DesignSpace:
    """The search space of a kind in the fair deployment study: bounds without arbitrary faces.

    The box is in the coordinates of the kind's `Layout` (the same vector, so the kernels, the
    exported C and every tuner see the same parameters), only wider, and each face says what
    it is: a ``physical`` face is a limit the study names (a term switched off; the gain at
    which one quantum of the sensors alone drives the full torque, past which the loop is a
    relay of the sensor; an operator's order range), an arbitrary one (None) is only a
    search limit. A tuned parameter near an arbitrary face means the box, not the
    controller, set it (`tuners.space.near_faces` finds them; the study counts them).

    Parameters
    ----------
    bounds
        (d, 2) lower/upper bounds, in the layout's order and units
    log_scale
        (d,) True where the search is in log10 space
    faces
        per parameter ``(lower, upper)``: the physical meaning of each face, or None for a
        face that is only a search limit
    """

    bounds: np.ndarray
    log_scale: np.ndarray
    faces: tuple[tuple[str | None, str | None], ...]

    def __post_init__(self) -> None:
        b = np.asarray(self.bounds, dtype=np.float64)
        if b.ndim != 2 or b.shape[1] != 2 or not np.all(b[:, 0] < b[:, 1]):
            raise ValueError(f"DesignSpace.bounds must be (d, 2) with lower < upper, got {b}")
        if len(self.faces) != len(b) or len(self.log_scale) != len(b):
            raise ValueError("DesignSpace.faces and log_scale need one entry per parameter")
        object.__setattr__(self, "bounds", b)
        object.__setattr__(self, "log_scale", np.asarray(self.log_scale, dtype=bool))

    @property
    def scale(self) -> list[str]:
        """Per-dimension scale for `tuners.space.Space`."""
        return ["log" if v else "linear" for v in self.log_scale]

    def face_meaning(self, index: int, face: str) -> str | None:
        """The physical meaning of face ``"lower"``/``"upper"`` of parameter ``index``, or
        None if it is only a search limit."""
        return self.faces[index][0 if face == "lower" else 1]

    def to_dict(self, names) -> dict:
        """The space as JSON data, per parameter name."""
        return {n: {"bounds": self.bounds[i].tolist(),
                    "scale": "log" if self.log_scale[i] else "linear",
                    "faces": list(self.faces[i])} for i, n in enumerate(names)}


#: The sensors the relay faces are computed from (the ``industrial`` profile of
#: `fohflc_gym.deployment`: a 16-bit encoder, 5 mrad/s rate noise), the torque limit and the
#: RK4 step of the scenarios [s].
RELAY_QUANTUM = 2 * np.pi / 2 ** 16
RELAY_RATE_NOISE = 5e-3
RELAY_TORQUE = 20.0
RELAY_STEP = 1e-4
#: A term's gain below which it adds less than 1e-4 N m at a 1 rad (or 1 rad/s) error.
OFF = "term off (< 1e-4 N m at a unit error)"


def relay_face(what: str, signal: float, full: float = RELAY_TORQUE, unit: str = "N m",
               margin: float = 10.0) -> tuple[float, str]:
    """The upper face of a gain: ``margin`` times the gain at which ``signal`` (one quantum of
    the sensors, in the gain's input units) alone drives ``full`` (the torque limit, or a
    fuzzy input's saturation at 1); past it the term is a relay of the sensor and a larger
    gain changes nothing but the chatter.

    Parameters
    ----------
    what : str
        The quantum, in words (its meaning's text).
    signal : float
        Its size in the gain's input units.
    full : float
        The output the term saturates at.
    unit : str
        That output's unit, for the text.
    margin : float
        How far past the relay gain the face lies.

    Returns
    -------
    bound : float
    meaning : str
    """
    g = margin * full / signal
    return g, f"relay: {margin:g}x the gain at which {what} alone drives {full:g} {unit}"


def design_space(rows) -> DesignSpace:
    """A `DesignSpace` from one ``(lower, upper, log, lower_meaning, upper_meaning)`` per
    parameter (a meaning None: an arbitrary face)."""
    return DesignSpace(np.array([[r[0], r[1]] for r in rows], dtype=np.float64),
                       np.array([r[2] for r in rows], dtype=bool),
                       tuple((r[3], r[4]) for r in rows))


#: ``pack(params, options, control_dt, torque_limit, sampled) -> Packed``
Packer = Callable[[Any, OperatorOptions, float, float, bool], Packed]


@dataclass(frozen=True, eq=False)
class ControllerKind:
    """One kind of controller, everything the project needs to know about it.

    Parameters
    ----------
    name
        registry key and CLI name (``"fohflc"``)
    label
        display name (``"FOHFLC"``), also the name of its policy class in
        `agents`
    params_class
        its frozen parameter dataclass (validates in ``__post_init__``)
    layout
        its flat vector
    kernel
        the compiled kernel it runs on, ``HYBRID``, ``PID``, ``MODEL`` or ``SMC`` of
        `fohflc_gym.control.kernels`
    packer
        ``(params, options, control_dt, torque_limit, sampled) -> Packed``
    default_params
        what it runs with when no parameters are given (the paper's where
        the paper gives them)
    paper_params
        the paper's parameters (Table 4), or None if the paper gives none
    takes_options
        whether `OperatorOptions` change it (the hybrid kinds)
    summary
        one line describing it (its policy class's docstring)
    no_paper
        the error message of `paper` for a kind without paper parameters
    check_params
        optional extra check of a parameter set (e.g. IOHFLC's orders = 1)
    for_scenario
        optional ``(params, scenario) -> params`` the evaluator applies before
        packing, for parameters that depend on the scenario run (the model-based kinds'
        ``model="exact"`` oracle)
    design_space
        the search space of the fair deployment study (None: the layout's box)
    display
        its label in tables, legends and text (``"PD+gravity"``); empty: `label`, or the
        name (`display_label`)
    color
        its matplotlib colour, the same in every panel of every figure (None: a spare one)
    baseline
        whether it is a model-based baseline (the baselines a control engineer expects,
        which the studies compare FOHFLC against)
    """

    name: str
    label: str
    params_class: type
    layout: Layout
    kernel: int
    packer: Packer
    default_params: Any
    paper_params: Any = None
    takes_options: bool = False
    summary: str = ""
    no_paper: str = ""
    check_params: Callable[[Any], None] | None = None
    for_scenario: Callable[[Any, Any], Any] | None = None
    #: the search space of the fair deployment study (None: the layout's box)
    design_space: DesignSpace | None = None
    display: str = ""
    color: str | None = None
    baseline: bool = False

    @property
    def display_label(self) -> str:
        """Its label in tables, legends and text: `display`, else `label`, else its name."""
        return self.display or self.label or self.name

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a controller kind needs a name, got {self.name!r}")
        if self.kernel not in KERNELS:
            allowed = ", ".join(f"{KERNEL_NAMES[k]} ({k})" for k in KERNELS)
            raise ValueError(f"kind {self.name}: kernel must be one of {allowed}, got "
                             f"{self.kernel!r}")
        if self.layout.kind != self.name or self.layout.params_class is not self.params_class:
            raise ValueError(f"kind {self.name}: its layout must be of kind {self.name!r} and "
                             f"class {self.params_class.__name__}")
        for p in (self.default_params, self.paper_params):
            if p is not None:
                self.check(p)
        if self.design_space is not None and len(self.design_space.bounds) != self.layout.dim:
            raise ValueError(f"kind {self.name}: its design space must have one row per "
                             f"parameter ({self.layout.dim})")

    def search_space(self) -> DesignSpace:
        """The kind's `design_space`, or its layout's box with arbitrary faces."""
        if self.design_space is not None:
            return self.design_space
        return DesignSpace(self.layout.bounds.copy(), self.layout.log_scale.copy(),
                           tuple((None, None) for _ in self.layout.names))

    def check(self, params) -> None:
        """ValueError unless ``params`` is a valid parameter set of this kind."""
        if not isinstance(params, self.params_class):
            raise ValueError(f"params must be {self.params_class.__name__}, got "
                             f"{type(params).__name__}")
        if self.check_params is not None:
            self.check_params(params)

    def resolve(self, params, scenario):
        """``params`` as run on ``scenario`` (`for_scenario`; unchanged by default)."""
        return params if self.for_scenario is None else self.for_scenario(params, scenario)

    def paper(self):
        """The paper's parameters; ValueError (`no_paper`) if the paper gives none."""
        if self.paper_params is None:
            raise ValueError(self.no_paper or f"the paper gives no {self.label} parameters; "
                             f"use the default or tune them")
        return self.paper_params

    def pack(self, params, options: OperatorOptions = DEFAULT_OPTIONS, control_dt: float = 1e-4,
             torque_limit: float = np.inf, sampled: bool = True) -> Packed:
        """Pack ``params`` for the kernel (`fohflc_gym.control.kernels`, the packed tuple).

        Parameters
        ----------
        params
            a parameter set of this kind (its ``params_class``)
        options
            operator realisation and coupling (kinds that take them)
        control_dt
            sample period of the ``sampled`` realisation [s] (Tustin)
        torque_limit
            the controller's output is clipped to +-torque_limit [N m]
        sampled
            also build the sampled sections; the Tustin design costs ~1 ms per operator, which
            a tuner evaluating in ``continuous`` timing need not pay

        Returns
        -------
        Packed
        """
        if not isinstance(params, self.params_class):
            raise ValueError(f"params must be {self.params_class.__name__}, got "
                             f"{type(params).__name__}")
        return self.packer(params, options, control_dt, torque_limit, sampled)

    def __repr__(self) -> str:
        return f"ControllerKind({self.name!r}, {self.params_class.__name__}, d={self.layout.dim})"
