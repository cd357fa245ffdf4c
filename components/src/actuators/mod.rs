//! Per-surface actuator models, limits, failures and surface sets (issue 5, in progress).
