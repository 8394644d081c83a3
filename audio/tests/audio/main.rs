//! propsonar-audio's integration tests, one binary: round trips and streaming (`files`), every
//! layout hound and sox write (`layouts`), hostile headers (`hostile`), raw PCM (`raw`).

mod common;

mod files;
mod hostile;
mod layouts;
mod raw;
