"""Search spaces: a box with a linear or logarithmic scale per dimension.

Tuners never see the box itself. They search the unit cube ``[0, 1]^d``; `Space` maps it
onto the box, uniformly in ``x`` for a ``"linear"`` dimension and uniformly in ``log10 x`` for a
``"log"`` one. A controller gain searched over ``[1e-4, 300]`` spans six decades: on a linear
scale 99.99 % of the box lies above 0.03, so a tuner would hardly ever try the small gains that
the paper's own optimum uses.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tuners import _checks, _portable

SCALES = ("linear", "log")


class Space:
    """A box ``bounds`` with a per-dimension scale, mapped to and from the unit cube.

    Parameters
    ----------
    bounds : array_like, shape (d, 2)
        ``bounds[i] = (lower_i, upper_i)`` with ``lower_i < upper_i``, all finite, in the
        units of the parameter.
    scale : str or sequence of str or bool
        ``"linear"``, ``"log"``, or a sequence of d of those (``True``/``False`` are
        accepted for log/linear, as in `fohflc_gym.control.base.Layout.log_scale`); a log
        dimension needs ``lower_i > 0``.

    Raises
    ------
    ValueError
        For reversed, equal or non-finite bounds, bounds that are not real numbers (``str``,
        ``bool``, ``complex``, ``None``: NumPy would cast them) and for an unknown scale.
    """

    def __init__(self, bounds, scale: str | Sequence | np.ndarray = "linear") -> None:
        # "0", True and 1j would be cast (or, for complex, fail naming nothing): refused by name
        b = _checks.real_array("bounds", bounds, "pairs (lower, upper) of finite real numbers")
        if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
            raise ValueError(f"bounds must have shape (d, 2) with d >= 1, got {b.shape}")
        if not np.all(np.isfinite(b)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(b), axis=1))[0])
            raise ValueError(f"bounds must be finite; bounds[{bad}] = {b[bad].tolist()}")
        bad_rows = np.flatnonzero(b[:, 0] >= b[:, 1])
        if bad_rows.size:
            i = int(bad_rows[0])
            kind = "equal" if b[i, 0] == b[i, 1] else "reversed"
            raise ValueError(f"bounds must have lower < upper in every row; bounds[{i}] = "
                             f"{b[i].tolist()} is {kind}")
        d = b.shape[0]
        if isinstance(scale, str):
            scales = [scale] * d
        else:
            scales = ["log" if s is True or s is np.True_ else
                      "linear" if s is False or s is np.False_ else s for s in scale]
            if len(scales) != d:
                raise ValueError(f"scale must be one of {SCALES} or a sequence of {d} of them, "
                                 f"got a sequence of {len(scales)}")
        for i, s in enumerate(scales):
            if s not in SCALES:
                raise ValueError(f"scale[{i}] must be one of {SCALES}, got {s!r}")
        log = np.array([s == "log" for s in scales])
        nonpos = np.flatnonzero(log & (b[:, 0] <= 0))
        if nonpos.size:
            i = int(nonpos[0])
            raise ValueError(f"scale[{i}] is 'log', which needs a lower bound > 0; bounds[{i}] = "
                             f"{b[i].tolist()}")
        b.flags.writeable = False
        log.flags.writeable = False
        self.bounds = b
        self.log = log
        # Scalar libm, not numpy's SIMD log10: the same bits on every CPU (tuners._portable).
        self._lo = np.where(log, _portable.log10(np.where(log, b[:, 0], 1.0)), b[:, 0])
        self._hi = np.where(log, _portable.log10(np.where(log, b[:, 1], 1.0)), b[:, 1])

    @property
    def dim(self) -> int:
        """Dimension d."""
        return self.bounds.shape[0]

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds, shape (d,)."""
        return self.bounds[:, 0]

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds, shape (d,)."""
        return self.bounds[:, 1]

    @property
    def scale(self) -> list[str]:
        """Scale of each dimension, ``"linear"`` or ``"log"``."""
        return ["log" if v else "linear" for v in self.log]

    def from_unit(self, U) -> np.ndarray:
        """Map points of the unit cube, shape (..., d), into the box.

        The result is clipped to the bounds: ``10 ** log10(300)`` is not exactly 300, and a tuner
        must never hand the objective a point outside the box. ``10 ** t`` is computed by scalar
        libm calls (`tuners._portable`), so the box point of a cube point has the same bits
        on every CPU.

        Parameters
        ----------
        U : array_like, shape (..., d)
            Points of ``[0, 1]^d``.

        Returns
        -------
        ndarray, shape (..., d)
            The box points.
        """
        U = np.asarray(U, dtype=np.float64)
        t = self._lo + U * (self._hi - self._lo)
        if self.log.any():
            X = np.where(self.log, _portable.exp10(np.where(self.log, t, 0.0)), t)
        else:
            X = t
        return np.clip(X, self.lower, self.upper)

    def to_unit(self, X) -> np.ndarray:
        """Map points of the box, shape (..., d), into the unit cube (clipped to [0, 1]).

        Parameters
        ----------
        X : array_like, shape (..., d)
            Points of the box.

        Returns
        -------
        ndarray, shape (..., d)
            The cube points.
        """
        X = np.asarray(X, dtype=np.float64)
        t = np.where(self.log, _portable.log10(np.where(self.log, np.maximum(X, 1e-300), 1.0)),
                     X)
        return np.clip((t - self._lo) / (self._hi - self._lo), 0.0, 1.0)

    def to_dict(self) -> dict:
        """Describe the space as JSON data.

        Returns
        -------
        dict
            ``{"bounds": [[lower, upper], ...], "scale": [...]}``.
        """
        return {"bounds": self.bounds.tolist(), "scale": self.scale}

    def __eq__(self, other: object) -> bool:
        """Compare bounds and scales."""
        return (isinstance(other, Space) and np.array_equal(self.bounds, other.bounds)
                and np.array_equal(self.log, other.log))

    def __hash__(self) -> int:
        """Hash bounds and scales."""
        return hash((self.bounds.tobytes(), self.log.tobytes()))

    def __repr__(self) -> str:
        """Show the dimension and how many dimensions are log-scaled."""
        n_log = int(self.log.sum())
        return f"Space(dim={self.dim}, log dims={n_log}, linear dims={self.dim - n_log})"


#: How close to a face a parameter counts as on it: this fraction of its range, measured in
#: the tuner's own coordinates (the unit cube of `Space`: log10 for a log dimension).
FACE_TOLERANCE = 0.01


def near_faces(space: Space, x, names: Sequence[str] | None = None,
               tol: float = FACE_TOLERANCE) -> list[dict]:
    """Find the parameters of ``x`` that ended within ``tol`` of a face of ``space``.

    Closeness is measured where the tuner searched: in the unit cube of `Space`, so a gain
    searched on a log scale over ``[1e-4, 1e6]`` is near its upper face above
    ``10 ** (6 - 0.01 * 10) = 7.9e5``, not above ``0.99e6``.

    Parameters
    ----------
    space : Space
        The box the tuner searched.
    x : array_like, shape (d,)
        One point of it (a tuned parameter vector).
    names : sequence of str, optional
        The parameters' names (default ``x0, x1, ...``).
    tol : float
        Fraction of the range, in (0, 0.5).

    Returns
    -------
    list of dict
        One ``{"name", "index", "face", "value"}`` per parameter near a face, ``face``
        being ``"lower"`` or ``"upper"``, in the order of the vector.

    Raises
    ------
    ValueError
        For ``x`` of another dimension or not finite, a ``tol`` outside (0, 0.5), or names
        of another length.
    """
    a = _checks.real_array("x", x, "finite real numbers")
    if a.shape != (space.dim,) or not np.all(np.isfinite(a)):
        raise ValueError(f"x must be {space.dim} finite numbers, got shape {a.shape}")
    if not (isinstance(tol, (int, float)) and not isinstance(tol, bool) and 0 < tol < 0.5):
        raise ValueError(f"tol must be in (0, 0.5), got {tol!r}")
    names = [f"x{i}" for i in range(space.dim)] if names is None else list(names)
    if len(names) != space.dim:
        raise ValueError(f"names must be {space.dim}, got {len(names)}")
    u = space.to_unit(a)
    out = []
    for i, ui in enumerate(u):
        face = "lower" if ui <= tol else "upper" if ui >= 1.0 - tol else None
        if face is not None:
            out.append({"name": names[i], "index": i, "face": face, "value": float(a[i])})
    return out
