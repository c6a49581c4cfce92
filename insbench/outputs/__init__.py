"""Outputs: they draw what they are handed: figures (``figures``), tables (``tables``) and Rerun
recordings (``recording``)."""
