"""Campaigns: many flights over the axes of a campaign file, on a Dask cluster.

* :mod:`.spec`: the campaign file, its validation and its expansion into rows;
* :mod:`.axes`: the ``team`` and ``cycles`` axes checked against the environments and missions;
* :mod:`.engine`: running the rows on Dask (:func:`run_campaign`);
* :mod:`.rows`: a flight's columns of a row (a team's totals and per-vehicle figures);
* :mod:`.dataset`: the incremental Parquet dataset of the results;
* :mod:`.report`: ``summary.md``, the printed table and the figures.
"""

from __future__ import annotations

from quadlab.campaign.dataset import COLUMNS, read_rows
from quadlab.campaign.engine import CampaignError, CampaignInterrupted, CampaignResult, local_cluster, run_campaign
from quadlab.campaign.spec import CampaignSpec, CampaignSpecError, load_spec, parse_spec

__all__ = ["COLUMNS", "CampaignError", "CampaignInterrupted", "CampaignResult", "CampaignSpec", "CampaignSpecError",
           "load_spec", "local_cluster", "parse_spec", "read_rows", "run_campaign"]
