//! The array evaluation of issue 16 (`propsonar eval --only array`): the shipped 2-, 3- and 4-mic
//! geometries on simulated scenes with turned walls, the reach matrix per geometry and condition,
//! the wall-angle sweep and the azimuth x lag maps that show why an array separates the ambient
//! source's echo from the propellers'.

pub mod geometries;
pub mod report;
pub mod run;
