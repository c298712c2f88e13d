//! skytrack-config
