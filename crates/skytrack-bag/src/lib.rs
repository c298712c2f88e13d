//! skytrack-bag
