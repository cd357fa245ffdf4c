//! The Stevens & Lewis F-16 (issue 5, in progress).
