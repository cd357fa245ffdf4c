//! Control math shared by the laws (issue 3, in progress).
