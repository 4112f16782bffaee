"""Harvest campaigns: many runs of ``vendemmia harvest`` over scenarios × seeds ×
configuration variants (faults injected), on local workers or a Ray cluster, their results in
a SQLite store, an aggregate report and its figure. The campaign layer uses the mission's;
the mission knows nothing of campaigns."""
