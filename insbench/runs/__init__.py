"""The engine: one align-then-navigate batch (``run``), the aids' registry (``aid_registry``),
the Monte-Carlo (``seeding``, ``worker``, ``executors``, ``montecarlo``, ``summary``), the
results folder (``storage``), the cost guard (``cost``), a filter by name (``filter_choice``)
and progress lines (``progress``).  The studies built on it are in ``insbench.studies``; the
engine never imports them."""
