//! skytrack-undistort
