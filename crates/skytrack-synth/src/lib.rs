//! skytrack-synth
