//! Controllers redesigned from an identified model: R-S-T pole placement and GPC (issue 4, in progress).
