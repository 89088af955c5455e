"""Display labels of what the front ends report (tables, legends, text): one owner.

An entry is a controller kind (`fohflc_gym.control.KINDS`), computed torque run on each
scenario's exact model (`ORACLE`, the oracle), a learned policy or NMPC. ``fohflc reproduce`` and
the studies read their labels here; a study that qualifies an entry (the robustness study's
"designer's model") builds its own on these.
"""

from __future__ import annotations

#: Computed torque with each scenario's exact model as its designer's model (``model="exact"``).
ORACLE = "ctc-oracle"
#: Nonlinear MPC on the designer's model (`agents.nmpc`).
NMPC_ENTRY = "nmpc"
#: entry name -> display label
LABELS = {"fohflc": "FOHFLC", "iohflc": "IOHFLC", "pid": "PID", "ctc": "CTC",
          "pd-gravity": "PD+gravity", ORACLE: "CTC (oracle: exact model)", "sac": "SAC",
          "ppo": "PPO", "td3": "TD3", "residual-sac": "residual SAC", NMPC_ENTRY: "NMPC"}

__all__ = ["LABELS", "NMPC_ENTRY", "ORACLE"]
