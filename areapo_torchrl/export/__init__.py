"""Policies in other people's formats: :mod:`.realaigym` writes RealAIGym (AI Olympics) leaderboard controllers."""

from areapo_torchrl.export.realaigym import (
    STAGE_FOLDERS,
    STAGES,
    RealAIGymExport,
    export_realaigym,
    load_exported_controller,
    policy_arrays,
    render_controller_file,
)

__all__ = [
    "STAGES",
    "STAGE_FOLDERS",
    "RealAIGymExport",
    "export_realaigym",
    "load_exported_controller",
    "policy_arrays",
    "render_controller_file",
]
