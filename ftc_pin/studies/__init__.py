"""studies layer: gain studies over many runs.

``tune`` (evolutionary tuning), ``tuned_league`` (every controller tuned alike, compared on
held-out samples), ``paper_eval`` (Table 3 of a gain set), ``pareto`` (Table 3
against ESO fidelity), ``ordering`` (does BC > BCESO > FTBCESO hold for other gains?) and
``study_report`` (their READMEs and figures).
"""
