"""Campaigns at scale: Monte Carlo runs and parameter sweeps into a resumable SQLite store.

::

    from hybridnav.campaign import load_sweep, run_campaign, summarize_store
    campaign = load_sweep("sweep.yaml")          # a scenario plus a `sweep:` block (docs/sweeps.md)
    run_campaign(campaign, "sweep.sqlite")       # all cores; resumes what the store lacks
    print(summarize_store("sweep.sqlite").text)

Runs of one variant (same world and gains; different start poses or noise) are simulated together
in one batched ``simulate`` call; each run's randomness comes from its id, so results never depend
on batches, engines or interruptions.
"""

from __future__ import annotations

from typing import Any

#: Each public name's module, imported on first use: ``hybridnav sweep run`` needs neither the
#: report's modules nor the process pool's (``concurrent.futures``, ``multiprocessing``)
_LAZY = {
    "BatchResult": "hybridnav.campaign._batch",
    "BatchTask": "hybridnav.campaign._batch",
    "Campaign": "hybridnav.campaign._spec",
    "CampaignResult": "hybridnav.campaign._runner",
    "DaskEngine": "hybridnav.campaign._engines",
    "Engine": "hybridnav.campaign._engines",
    "Factor": "hybridnav.campaign._spec",
    "LocalEngine": "hybridnav.campaign._engines",
    "SerialEngine": "hybridnav.campaign._engines",
    "Store": "hybridnav.campaign._store",
    "StoreSummary": "hybridnav.campaign._report",
    "SweepSpec": "hybridnav.campaign._spec",
    "Variant": "hybridnav.campaign._sampling",
    "build_variant": "hybridnav.campaign._sampling",
    "default_batch_size": "hybridnav.campaign._batch",
    "load_sweep": "hybridnav.campaign._spec",
    "make_engine": "hybridnav.campaign._engines",
    "open_store": "hybridnav.campaign._store",
    "plan_batches": "hybridnav.campaign._batch",
    "plot_store": "hybridnav.campaign._report",
    "read_store": "hybridnav.campaign._store",
    "run_batch": "hybridnav.campaign._batch",
    "run_campaign": "hybridnav.campaign._runner",
    "sample_starts": "hybridnav.campaign._sampling",
    "summarize_store": "hybridnav.campaign._report",
    "sweep_from_dict": "hybridnav.campaign._spec",
    "group_statistics": "hybridnav.campaign._report",
    "numeric_column": "hybridnav.campaign._report",
    "parameter_columns": "hybridnav.campaign._report",
    "parameter_groups": "hybridnav.campaign._report",
    "sweep_from_file_data": "hybridnav.campaign._spec",
    "write_store_page": "hybridnav.campaign._html",
}

__all__ = [
    "BatchResult",
    "BatchTask",
    "Campaign",
    "CampaignResult",
    "DaskEngine",
    "Engine",
    "Factor",
    "LocalEngine",
    "SerialEngine",
    "Store",
    "StoreSummary",
    "SweepSpec",
    "Variant",
    "build_variant",
    "default_batch_size",
    "load_sweep",
    "make_engine",
    "open_store",
    "plan_batches",
    "plot_store",
    "read_store",
    "run_batch",
    "run_campaign",
    "sample_starts",
    "summarize_store",
    "sweep_from_dict",
    "group_statistics",
    "numeric_column",
    "parameter_columns",
    "parameter_groups",
    "sweep_from_file_data",
    "write_store_page",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'hybridnav.campaign' has no attribute {name!r}")
    import importlib

    # looked up each time, not kept here: what the module holds now (a test may replace it)
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(set(__all__) | {name for name in globals() if name.startswith("__")})
