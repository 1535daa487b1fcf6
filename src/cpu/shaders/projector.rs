//! Twin of `shaders/projector.wgsl`.
