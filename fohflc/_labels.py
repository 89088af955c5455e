"""Display labels of what the front ends report (tables, legends, text): one owner.

An entry is a controller kind (`fohflc_gym.control.KINDS`: its label is the kind's own,
`fohflc_gym.control.base.ControllerKind.display_label`, so a registered kind has one), computed
torque run on each scenario's exact model (`ORACLE`, the oracle), a learned policy or NMPC.
``fohflc reproduce`` and the studies read their labels here; a study that qualifies an entry (the
robustness study's "designer's model") builds its own on these. Colours: `COLORS`.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

#: Computed torque with each scenario's exact model as its designer's model (``model="exact"``).
ORACLE = "ctc-oracle"
#: Nonlinear MPC on the designer's model (`agents.nmpc`).
NMPC_ENTRY = "nmpc"
#: The entries that are not controller kinds: name -> display label.
OTHER_LABELS = {ORACLE: "CTC (oracle: exact model)", "sac": "SAC", "ppo": "PPO", "td3": "TD3",
                "residual-sac": "residual SAC", NMPC_ENTRY: "NMPC"}


class _Labels(Mapping):
    """entry name -> display label: the registered kinds (live, in registration order), then
    `OTHER_LABELS`."""

    def __getitem__(self, name: str) -> str:
        from fohflc_gym.control import KINDS

        if isinstance(name, str) and name in KINDS:
            return KINDS[name].display_label
        return OTHER_LABELS[name]

    def __iter__(self) -> Iterator[str]:
        from fohflc_gym.control import KINDS

        return iter([*KINDS, *(e for e in OTHER_LABELS if e not in KINDS)])

    def __len__(self) -> int:
        return len(list(iter(self)))

    def __repr__(self) -> str:
        return repr(dict(self))


class _Colors(Mapping):
    """entry name -> matplotlib colour (`fohflc_gym.plots.controller_colors`, one colour per
    controller across panels), over the entries of `LABELS`."""

    def __getitem__(self, name: str) -> str:
        from fohflc_gym.plots import controller_colors

        if name not in LABELS:
            raise KeyError(name)
        return controller_colors(list(LABELS))[name]

    def __iter__(self) -> Iterator[str]:
        return iter(LABELS)

    def __len__(self) -> int:
        return len(LABELS)


#: entry name -> display label
LABELS: Mapping[str, str] = _Labels()
#: entry name -> plot colour
COLORS: Mapping[str, str] = _Colors()

__all__ = ["COLORS", "LABELS", "NMPC_ENTRY", "ORACLE", "OTHER_LABELS"]
