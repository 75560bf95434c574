"""What-if campaigns on the twin, run on Dask distributed (``heli_twin.campaigns.engine``).

``robustness``: sampled plants against the nominal design, every scenario and controller.
``design``: the paper's Ts / N trade-off (Remark 16), measured.

A campaign is built from plain options (``make(name, **options)``), so a worker rebuilds the
same campaign from them; its cases carry every number they need, and a case's randomness comes
from (seed, case id) alone.
"""

from __future__ import annotations

from heli_twin.registry import Registry

CAMPAIGNS: Registry[type] = Registry("campaign")


def make(name: str, **options):
    """The campaign ``name`` with ``options`` (each campaign checks its own)."""
    return CAMPAIGNS.get(name)(**options)


def _register() -> None:
    from heli_twin.campaigns.design import DesignCampaign
    from heli_twin.campaigns.robustness import RobustnessCampaign

    CAMPAIGNS.add("robustness", RobustnessCampaign)
    CAMPAIGNS.add("design", DesignCampaign)


_register()
