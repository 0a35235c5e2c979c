//! Integration tests of the pipeline on a tiny stand-in study whose task kinds compute a few
//! numbers and write small files (see `support`).

mod crash;
mod runs;
mod schema;
mod stops;
mod support;
