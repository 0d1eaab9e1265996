"""Campaigns: Monte Carlo of whole missions (issue 14), the pure parts.

``dispersions``: what varies from run to run and how each run's values are drawn from (seed,
run index); ``report``: the statistics of a campaign's results; ``certificate``: the thesis
chapter 3 quadratic-stability certificate of the cascade over the dispersion box. Running the
flights, Dask and Parquet live in ``uautopilot.cli.campaign``.
"""
