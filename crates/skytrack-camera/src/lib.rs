//! skytrack-camera
