//! propsonar-eval: the accuracy evaluation on simulated scenes (`propsonar eval`), the closed-loop
//! SITL demo (`propsonar demo`), and the PNG plots and reports both write.

pub mod accuracy;
pub mod array;
pub mod demo;
pub mod plot;
