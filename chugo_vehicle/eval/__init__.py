"""Evaluation of runs: bags to series, tables, plots and the experiment report."""
