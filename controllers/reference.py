"""What the controller is asked to do at one tick: torso and swing-foot references, stance, terrain."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NoReturn

import numpy as np

from controllers.dynamics.checks import all_finite

MIN_STANCE_FEET = 2
"""The fewest stance feet a reference may have (the compiled tick's ``MIN_STANCE_FEET``): a trot's diagonal pair."""


def _arr(name: str, x, shape: tuple[int, ...]) -> np.ndarray:
    a = np.array(x, dtype=np.float64, copy=True)
    if a.shape != shape:
        raise ValueError(f"reference {name} must have shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


_I3 = np.eye(3)

def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


_DEFAULTS = {
    "torso_vel": _frozen(np.zeros(3)), "torso_acc": _frozen(np.zeros(3)), "torso_angvel": _frozen(np.zeros(3)),
    "torso_angacc": _frozen(np.zeros(3)), "foot_pos": _frozen(np.zeros((4, 3))), "foot_vel": _frozen(np.zeros((4, 3))),
    "foot_acc": _frozen(np.zeros((4, 3))), "normals": _frozen(np.tile([0.0, 0.0, 1.0], (4, 1))),
    "f_min_N": _frozen(np.full(4, 10.0)), "f_max_N": _frozen(np.full(4, 1000.0)),
}

_FIELDS = (("torso_pos", (3,)), ("torso_vel", (3,)), ("torso_acc", (3,)), ("torso_rot", (3, 3)),
           ("torso_angvel", (3,)), ("torso_angacc", (3,)), ("foot_pos", (4, 3)), ("foot_vel", (4, 3)),
           ("foot_acc", (4, 3)), ("normals", (4, 3)), ("f_min_N", (4,)), ("f_max_N", (4,)))
_FIELD_NAMES = frozenset(name for name, _ in _FIELDS)
_REQUIRED = _FIELD_NAMES - _DEFAULTS.keys()  # torso_pos and torso_rot

def _refuse_non_finite(fields) -> NoReturn:
    """Raise the ValueError that names every (name, array) of ``fields`` holding NaN or inf."""
    bad = [name for name, a in fields if not np.isfinite(a).all()]
    raise ValueError(f"reference {', '.join(bad)} contains NaN or inf")


_STANCES: dict[tuple, tuple[bool, bool, bool, bool]] = {}  # stance flags as given → checked tuple of bools


def _checked_stance(stance) -> tuple[bool, bool, bool, bool]:
    """``stance`` as a tuple of 4 bools with at least :data:`MIN_STANCE_FEET` True (ValueError otherwise);
    memoised, since the gaits pass the same few tuples every tick."""
    try:
        hit = _STANCES.get(stance)
    except TypeError:  # unhashable (a list or an array)
        hit = None
    if hit is not None:
        return hit
    flags = tuple(bool(s) for s in stance)
    if len(flags) != 4 or sum(flags) < MIN_STANCE_FEET:
        raise ValueError(f"reference stance {flags} must have 4 flags (LF, LH, RF, RH) with at least "
                         f"{MIN_STANCE_FEET} stance feet, got {sum(flags)} stance feet")
    if isinstance(stance, tuple) and len(_STANCES) < 64:
        _STANCES[stance] = flags
    return flags


@dataclass(frozen=True)
class Reference:
    """Desired motion at one control tick (world frame, SI units).

    Attributes:
        stance: per leg (LF, LH, RF, RH), True if the foot is a contact constraint.
        torso_pos: base-origin position (3) [m]; torso_vel (3) [m/s]; torso_acc (3) [m/s²].
        torso_rot: base orientation (3×3, base → world); torso_angvel (3) [rad/s]; torso_angacc (3) [rad/s²].
        foot_pos, foot_vel, foot_acc: swing-foot contact-point references (4×3) [m, m/s, m/s²]; rows of
            stance legs are ignored.
        normals: terrain normal under each foot (4×3), unit vectors.
        f_min_N, f_max_N: normal-force bounds per foot (4) [N]; the gait ramps them at contact switches.
    """

    stance: tuple[bool, bool, bool, bool]
    torso_pos: np.ndarray
    torso_rot: np.ndarray
    torso_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torso_acc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torso_angvel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torso_angacc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    foot_pos: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    foot_vel: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    foot_acc: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    normals: np.ndarray = field(default_factory=lambda: np.tile([0.0, 0.0, 1.0], (4, 1)))
    f_min_N: np.ndarray = field(default_factory=lambda: np.full(4, 10.0))
    f_max_N: np.ndarray = field(default_factory=lambda: np.full(4, 1000.0))

    def __post_init__(self) -> None:
        stance = tuple(bool(s) for s in self.stance)
        if len(stance) != 4:
            raise ValueError(f"reference stance must have 4 flags (LF, LH, RF, RH), got {self.stance}")
        if sum(stance) < MIN_STANCE_FEET:
            raise ValueError(
                f"reference stance {stance} has {sum(stance)} stance feet; the controller accepts {MIN_STANCE_FEET} "
                "to 4 (two, a trot's diagonal pair, leave the torso underactuated; one or none is no stance)"
            )
        object.__setattr__(self, "stance", stance)
        arrays = [_arr(name, getattr(self, name), shape) for name, shape in _FIELDS]
        if not np.isfinite(np.concatenate([a.ravel() for a in arrays])).all():
            _refuse_non_finite(((name, a) for (name, _), a in zip(_FIELDS, arrays, strict=True)))
        for (name, _), a in zip(_FIELDS, arrays, strict=True):
            object.__setattr__(self, name, a)
        R = self.torso_rot
        det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1]) - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
               + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0]))
        if np.abs(R.T @ R - _I3).max() > 1e-6 or det < 0:
            raise ValueError(f"reference torso_rot must be a rotation matrix, got {R.tolist()}")
        sq = (self.normals * self.normals).sum(axis=1)
        if np.abs(sq - 1.0).max() > 2e-6:
            raise ValueError(f"reference normals must be unit vectors, got norms {np.sqrt(sq).tolist()}")
        if self.f_min_N.min() < 0 or (self.f_max_N - self.f_min_N).min() < 0:
            raise ValueError(f"need 0 <= f_min_N <= f_max_N, got {self.f_min_N.tolist()}, {self.f_max_N.tolist()}")

    def with_torso(self, torso_pos: np.ndarray, torso_rot: np.ndarray) -> Reference:
        """This reference with another torso position (3) [m] and rotation (3×3); every other field is shared.

        For references this package computes (a residual policy's offsets): like :meth:`trusted`, the new
        arrays are made read-only and refused if they hold NaN/inf; the rotation is not re-checked.
        """
        if not all_finite(torso_pos, torso_rot):
            _refuse_non_finite((("torso_pos", torso_pos), ("torso_rot", torso_rot)))
        torso_pos.setflags(write=False)
        torso_rot.setflags(write=False)
        return self._sharing({"torso_pos": torso_pos, "torso_rot": torso_rot})

    def with_packed(self, stance: tuple[bool, bool, bool, bool], buffer: np.ndarray,
                    slices: tuple[tuple[str, int, int, tuple[int, ...]], ...]) -> Reference:
        """This reference with ``stance`` and the fields packed in one float64 ``buffer``: field ``name``
        becomes the view ``buffer[a:b]`` (reshaped to ``shape``) for each ``(name, a, b, shape)`` of
        ``slices``; every other field is shared with this one.

        For references this package computes (a gait builds one buffer per tick and keeps a base
        reference with its constant fields): like :meth:`trusted`, the buffer is made read-only and refused
        if it holds NaN/inf (naming the field), and the stance must have 4 flags with at least two feet.
        """
        if not all_finite(buffer):
            _refuse_non_finite((name, buffer[a:b]) for name, a, b, _ in slices)
        buffer.setflags(write=False)  # its views are read-only too
        fields = {name: buffer[a:b] if len(shape) == 1 else buffer[a:b].reshape(shape) for name, a, b, shape in slices}
        fields["stance"] = _checked_stance(stance)
        return self._sharing(fields)

    def _sharing(self, fields: dict) -> Reference:
        """A copy of this reference with ``fields`` replaced (checked by the caller), every other array shared.
        A frozen dataclass keeps its fields in ``__dict__``: one update instead of the constructor's checks."""
        obj = object.__new__(type(self))
        obj.__dict__.update(self.__dict__)
        obj.__dict__.update(fields)
        return obj

    @classmethod
    def trusted(cls, stance: tuple[bool, bool, bool, bool], **arrays: np.ndarray) -> Reference:
        """A reference from arrays this package computed itself (the gaits, the residual env).

        Skips the shape, rotation, unit-normal and force-bound checks of the constructor (they cost
        about 0.1 ms, a fifth of a 400 Hz tick's Python time) but still refuses NaN/inf and fewer than
        two stance feet. Arrays are not copied: they are made read-only, so the caller must not
        reuse them. Missing fields (or None) take the constructor's defaults.
        """
        arrays = {k: a for k, a in arrays.items() if a is not None}
        stance = _checked_stance(stance)
        unknown = arrays.keys() - _FIELD_NAMES
        if unknown:
            raise TypeError(f"unknown reference field(s) {sorted(unknown)}")
        missing = _REQUIRED - arrays.keys()
        if missing:
            raise TypeError(f"reference field(s) {sorted(missing)} missing")
        for a in arrays.values():
            a.setflags(write=False)
        if not all_finite(*arrays.values()):
            _refuse_non_finite(arrays.items())
        obj = object.__new__(cls)
        # A frozen dataclass keeps its fields in __dict__: fill it in one update instead of 13 setattr calls.
        values = obj.__dict__
        values.update(_DEFAULTS)
        values.update(arrays)
        values["stance"] = stance
        return obj
