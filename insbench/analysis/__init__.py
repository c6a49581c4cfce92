"""Scoring: the paper's TRMS and other metrics (``metrics``), its closed-form indices
(``index``)."""
