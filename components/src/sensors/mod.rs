//! Sensor models and sensor faults (issue 5, in progress).
