//! skytrack-image
