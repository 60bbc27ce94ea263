"""Fault campaigns and gain tuning: many runs of one arm, locally or on a Dask cluster.

``source`` (where the arm comes from), ``spec`` (the sampled distributions), ``campaign``
(samples → scenarios → rows), ``run`` (run or resume a campaign into its folder), ``executors``
(the tasks, process pool, Dask), ``table`` (the CSV, summaries, plots), ``reporters`` (what the
complete rows become: summary, paired comparison, figures, envelope, league).
"""

from ftc_pin.campaign.campaign import Campaign
from ftc_pin.campaign.run import CampaignResult, run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.campaign.spec import CAMPAIGN_FAULT_KINDS, CampaignSpec, Sample
from ftc_pin.campaign.table import CampaignError, read_table, summarize, summary_text

__all__ = ["CAMPAIGN_FAULT_KINDS", "Campaign", "CampaignError", "CampaignResult", "CampaignSpec",
           "RobotSource", "Sample", "read_table", "run_campaign", "summarize", "summary_text"]
