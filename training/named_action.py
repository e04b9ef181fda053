"""An action of the residual env named by its action table's knobs, ``"period=-1,swing_apex=-1,torso_stiffness=1"``
(the knobs not named stay at zero), and its uses: a constant-action baseline (``quad-eval --constant-action``), a
warm start of the residual policy (``quad-train --init-action``) and, with values that are log standard deviations,
the policy's initial exploration noise per knob (``quad-train --init-log-std``).

The warm start starts PPO's Gaussian policy at that action instead of zero (the analytic controller). The policy's
last layer is set so: its bias is the action,
its weights stay SB3's orthogonal initialisation of gain 0.01 (a state-dependent part of a few hundredths). PPO then
trains every parameter as usual, so the warm start is where the search begins, not a bound on where it ends. The
residual env's zero action stays the analytic controller, bit for bit; this only moves the policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_env.envs.residual_actions import ACTION_NAMES, check_knob_names, free_knobs, knob_names, table_of


def parse_named_action(text: str, gait: str, flag: str = "--init-action",
                       bounds: tuple[float, float, str] = (-1.0, 1.0, "actions"),
                       table: str | None = None) -> dict[str, float]:
    """``"name=value,..."`` → {name: value}, in the order of the action table (``table`` of ``gait``; None: the
    gait's own); ``ValueError`` (naming ``flag``) for an unknown knob, a repeated one, or a value that is not a number
    in ``bounds`` (low, high, what the values are)."""

    if gait not in ACTION_NAMES:
        raise ValueError(f"unknown gait {gait!r}; expected one of {list(ACTION_NAMES)}")
    t = table_of(gait, table)
    names = t.knobs
    given: dict[str, float] = {}
    for part in text.split(","):
        name, sep, value = part.strip().partition("=")
        name = name.strip()
        if not sep:
            raise ValueError(f"{flag} entries are NAME=VALUE, got {part!r} in {text!r}")
        if name not in names:
            raise ValueError(f"{flag}: unknown knob {name!r} of the {t.label} action table; expected one of "
                             f"{list(names)}")
        if name in given:
            raise ValueError(f"{flag} repeats {name!r}: {text!r}")
        try:
            v = float(value)
        except ValueError:
            raise ValueError(f"{flag} {name}: {value!r} is not a number") from None
        low, high, what = bounds
        if not (low <= v <= high):
            raise ValueError(f"{flag} {name}={v}: {what} lie in [{low:g}, {high:g}]")
        given[name] = v
    return {n: given[n] for n in names if n in given}


def named_action_vector(named: dict[str, float], gait: str, held: dict[str, float] | None = None,
                        flag: str = "--init-action", table: str | None = None) -> np.ndarray:
    """The policy's action (float32) of a parsed named action: the named knobs, zero elsewhere, over the knobs the
    policy acts on (the table's, ``table`` of ``gait``, less those ``held``); ``ValueError`` naming a knob the table
    does not have or one that is held (``flag``: the option the names came from)."""
    names = _table_names(named, gait, held, flag, table)
    return np.array([named.get(n, 0.0) for n in names], dtype=np.float32)


def _table_names(named: dict[str, float], gait: str, held: dict[str, float] | None = None,
                 flag: str = "--init-action", table: str | None = None) -> tuple[str, ...]:
    """The knobs the policy acts on in the action table (``table`` of ``gait``) with ``held`` held; ``ValueError``
    naming the knobs of ``named`` the table does not have, or those held."""

    check_knob_names(named, gait, table=table)
    names = knob_names(gait, table)
    fixed = sorted(set(named) & set(held or {}), key=names.index)
    if fixed:
        raise ValueError(f"{flag} names {fixed}, which --hold-knobs holds (the policy does not act on them)")
    return free_knobs(gait, held, table)


def set_initial_mean(model: Any, action: np.ndarray) -> None:
    """Make ``action`` the bias of a fresh PPO policy's mean-action layer (``policy.action_net``)."""
    import torch

    net = model.policy.action_net
    if net.bias.shape != (len(action),):
        raise ValueError(f"the policy acts in {tuple(net.bias.shape)}, the warm start has {len(action)} entries")
    with torch.no_grad():
        net.bias.copy_(torch.as_tensor(action, dtype=net.bias.dtype))


LOG_STD_BOUNDS = (-5.0, 1.0, "log standard deviations")
"""``--init-log-std`` values: a policy std from e^-5 = 0.007 (a knob held still) to e^1 = 2.7 (legged_gym's 1 and more)."""


def set_initial_log_std(model: Any, log_std: dict[str, float], gait: str, held: dict[str, float] | None = None,
                        table: str | None = None) -> None:
    """Set a fresh PPO policy's initial log standard deviation (``policy.log_std``, one per knob the policy acts on,
    the table's (``table`` of ``gait``) less those ``held``) of the named knobs; the others keep the configured
    ``log_std_init``. PPO then trains every entry as usual."""
    import torch


    names = _table_names(log_std, gait, held, "--init-log-std", table)
    param = model.policy.log_std
    if param.shape != (len(names),):
        raise ValueError(f"the policy acts in {tuple(param.shape)}, the {table_of(gait, table).label} table (less the held knobs) has "
                         f"{len(names)} knobs")
    with torch.no_grad():
        for name, value in log_std.items():
            param[names.index(name)] = float(value)
