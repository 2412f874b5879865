//! Surface tracing (§3). Being written.
