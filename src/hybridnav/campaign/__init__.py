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

from hybridnav.campaign._batch import BatchResult, BatchTask, default_batch_size, plan_batches, run_batch
from hybridnav.campaign._html import write_store_page
from hybridnav.campaign._engines import DaskEngine, Engine, LocalEngine, SerialEngine, make_engine
from hybridnav.campaign._report import (
    StoreSummary,
    group_statistics,
    numeric_column,
    parameter_columns,
    parameter_groups,
    plot_store,
    summarize_store,
)
from hybridnav.campaign._runner import CampaignResult, run_campaign
from hybridnav.campaign._sampling import Variant, build_variant, sample_starts
from hybridnav.campaign._spec import Campaign, Factor, SweepSpec, load_sweep, sweep_from_dict, sweep_from_file_data
from hybridnav.campaign._store import Store, open_store, read_store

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
