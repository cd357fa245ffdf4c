//! Reference models, baselines and the adaptive laws of the studies (issue 3, in progress).
