"""Restoring a scan bundle into an archival master and its report (paper Sec. 4-5), shared by
`station process`, the workers and `station reprocess`."""
