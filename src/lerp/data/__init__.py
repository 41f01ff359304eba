"""Data: trajectory records and their ``.npz`` format, rollout collection (eq. 10), ranked snippet pairs."""
