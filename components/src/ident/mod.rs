//! Online identification (issue 4, in progress).
