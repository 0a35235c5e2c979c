//! Timing the overlap kernel without criterion (for `jamflow bench overlap`).
