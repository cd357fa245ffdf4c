//! What a node does in a frame, free of I/O: its [`Inbox`] of received samples by frame, and the
//! [`NodeRunner`] that checks the released inputs have arrived, latches or holds them, steps the
//! core, stamps the outputs and makes the heartbeat.
//!
//! Why apart from the processes: the process shell and the in-process runner both drive cores
//! through this room, so a node sees the same inputs and writes the same records in either mode,
//! and the conventions (hold on reject, placeholders for missing outputs) are tested without IPC.
mod inbox;
mod runner;

pub use inbox::{Histories, History, Inbox, Latch, HISTORY};
pub use runner::{Counters, HeartbeatSource, NodeRunner, Produced, OVERRUN_EVENTS};
