//! Linear state-space plants with uncertainty and scheduled changes (issue 5, in progress).
